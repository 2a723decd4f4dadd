"""See a motion in the browser: :func:`motion_scene` reads it off the simulator, :func:`write_html`
writes one self-contained HTML file (three.js inside), and ``bsr-gym studio`` composes controllers
on a timeline in a local web app (:mod:`bsr_gym.viewer.studio`)."""
from bsr_gym.viewer.html import viewer_html, write_html
from bsr_gym.viewer.scene import Segment, motion_scene

__all__ = ["Segment", "motion_scene", "viewer_html", "write_html"]
