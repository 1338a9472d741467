#!/usr/bin/env bash
# The oldest dependencies qbrl supports: build a throwaway venv with them and run the quantum
# tests (Aer executor, engine, compile-on-Aer, the Aer fast path and its fallback, bounded caches).
# Usage: bash .ci/oldest.sh [VENV_DIR]   (default /tmp/qbrl-oldest; reused when present)
# Pins: the lower bounds recommended in docs/quantum.md ("The Aer fast path and its fallback").
set -euo pipefail
cd "$(dirname "$0")/.."
VENV="${1:-/tmp/qbrl-oldest}"
PY="${PYTHON:-$(command -v python3.11 || command -v python3)}"
QISKIT="${QISKIT:-qiskit==2.2.0}"
AER="${AER:-qiskit-aer==0.18.2}"
[ -x "$VENV/bin/python" ] || "$PY" -m venv "$VENV"
"$VENV/bin/pip" install -q "$QISKIT" "$AER" "numpy>=1.26" "networkx>=3.2" \
    "pytest>=8" "pytest-xdist>=3.5" "hypothesis>=6.100" "scipy>=1.11"
export PYTHONPATH="$PWD"  # qbrl from this checkout, not installed (nothing is built here)
"$VENV/bin/python" -c "import qiskit, qiskit_aer; print('oldest:', 'qiskit', qiskit.__version__, 'qiskit-aer', qiskit_aer.__version__)"
"$VENV/bin/python" -m pytest -q -n 2 -p no:cacheprovider \
    tests/test_quantum_aer.py tests/test_quantum_engine.py tests/test_compile_aer.py \
    tests/test_aer_fastpath.py tests/test_executor_memory.py tests/test_aer_ladder.py
