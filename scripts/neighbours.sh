#!/bin/bash
# Experiment: the done sequence (scenarios/walk_sequence.yaml) under the 12 one-parameter neighbours of the
# defaults (k_step, k_cop, the DCM filter, torso_kp, CoM height, step height, a few % either way), 2 at a time.
# usage: scripts/neighbours.sh OUT_DIR [--set walking.X=Y ...]   (from the repository root, the venv active)
OUT=$1; shift; EXTRA="$*"
mkdir -p "$OUT"
printf "%s\n" walking.k_step=0.29 walking.k_step=0.31 walking.k_cop=2.4 walking.k_cop=2.6 walking.dcm_filter_hz=18 \
  walking.dcm_filter_hz=22 walking.torso_kp=290 walking.torso_kp=310 walking.com_height_m=0.655 \
  walking.com_height_m=0.665 walking.step_height_m=0.058 walking.step_height_m=0.062 | \
  xargs -P 2 -I{} bash -c "WALK_EXP_OUT=$OUT/{} python scripts/walk_exp.py --yaml scenarios/walk_sequence.yaml --quiet $EXTRA --set {} 2>&1 | grep '\"fell\"' | cut -c1-110 | sed 's/^/{} /'"
