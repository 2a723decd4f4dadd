# Two commands on a fresh machine (Python 3.10+, no GPU, no display):
#   make run    set up .venv and run the main job (a short search on Mr. Jello jumping)
#   make test   set up .venv and run the test suite
PYTHON ?= python3
VENV ?= .venv
# The CPU build of torch (for the `rl` extra); a bare `torch` would pull a CUDA build of several GB.
TORCH ?= torch==2.13.0
RUN_OUT ?= runs/mr-jello-jump

BIN := $(VENV)/bin

.PHONY: setup run test bench clean

setup: $(VENV)/.installed

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet "$(TORCH)"
	$(BIN)/python -m pip install --quiet -e ".[rl,viz,ray,studio,mujoco,docs,test]"
	touch $@

# The search on the compiled mass-spring engine (the same motions as PyBullet's to 3e-8 m, 55-100x
# faster), then its best controller played on PyBullet, the reference engine: both fitnesses printed.
# Writes history, best controller, learning curve and a GIF of the jump into $(RUN_OUT).
run: setup
	rm -rf $(RUN_OUT)
	$(BIN)/bsr-gym train BSR/MrJelloJump-v0 --optimizer cmaes --budget 6000 --seed 0 --env-kwarg backend=numba --out $(RUN_OUT)
	$(BIN)/bsr-gym replay $(RUN_OUT) --env-kwarg backend=pybullet --no-video

# One pytest worker per core (pytest-xdist), at most 4; the Ray tests share one (--dist loadgroup).
test: setup
	$(BIN)/python -m pytest -n auto --maxprocesses 4 --dist loadgroup

bench: setup
	$(BIN)/python benchmarks/bench_mr_jello.py
	$(BIN)/python benchmarks/bench_articulated.py
	$(BIN)/python benchmarks/bench_workers.py

clean:
	rm -rf $(VENV) runs
