#!/usr/bin/env bash
# Every shipped model from scratch, in the order they depend on each other:
# the forecasters (the advisor's projection rule reads forecast-long), the
# advisor's gate (trained on missions advised by those rules), then design 2
# of the forecasting experiments on missions advised with that gate.
#
#   bash train/reproduce.sh                    # from the repository root
#
# Environment: as the pipelines' own scripts (BUDGET, JOBS, VENV,
# CARGO_TARGET_DIR, DATA for the forecasting sets).
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
cd "$ROOT"
# Design 2 needs the gate trained below, so it runs last.
DESIGN2=skip bash train/forecast/reproduce.sh
bash train/advisor/reproduce.sh
bash train/forecast/design2.sh
