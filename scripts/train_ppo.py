"""Train PPO on the navigation env: the same code as ``zcbf-gym train``.

    python scripts/train_ppo.py --filter cbf-zone --total-steps 200000 --out runs/cbf-zone
    python scripts/train_ppo.py --filter none --total-steps 200000 --out runs/none

Every option of ``zcbf-gym train --help`` is accepted.
"""

from __future__ import annotations

import sys

from zcbf_gym.cli import main

if __name__ == "__main__":  # guard needed: SubprocVecEnv workers re-import the main module
    raise SystemExit(main(["train", *sys.argv[1:]]))
