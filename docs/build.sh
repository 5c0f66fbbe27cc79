#!/usr/bin/env bash
# Build the documentation site with warnings as errors, then run its tutorials (doctest).
# Usage (from anywhere): bash docs/build.sh   -> docs/_build/html/index.html
# Install first: pip install -e ".[docs]"  (no network is needed during the build)
set -euo pipefail
cd "$(dirname "$0")"
python -m sphinx -W --keep-going -q -b html . _build/html
python -m sphinx -W --keep-going -q -b doctest . _build/doctest
