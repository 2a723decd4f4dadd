"""python -m bsr_gym.cli"""
import sys

from bsr_gym.cli import main

sys.exit(main())
