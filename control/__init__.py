"""Control: whole-body IK, standing balance, state estimation, ruckig smoothing, gains.

Note: ``control`` is also python-control's import name on PyPI; the Makefile's .venv keeps
this stack isolated from it.
"""
