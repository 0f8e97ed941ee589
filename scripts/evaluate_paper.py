"""Reproduce the paper's comparison: ``zcbf-gym evaluate`` with the paper's defaults.

Every argument is passed on (``python scripts/evaluate_paper.py --help``); the defaults
run the five methods of the paper on its layouts with seed 0 into ``results/paper``.
"""

from __future__ import annotations

import sys

from zcbf_gym.cli import main

if __name__ == "__main__":
    raise SystemExit(main(["evaluate", *sys.argv[1:]]))
