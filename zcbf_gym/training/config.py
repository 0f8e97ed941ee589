"""TrainConfig: everything that defines one PPO training run, validated up front."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from zcbf_gym.common.validation import (
    NON_NEGATIVE,
    POSITIVE,
    check_choice,
    check_known_keys,
    check_reals,
    check_str,
    check_typed_fields,
)
from zcbf_gym.control.methods import filter_method_names

#: What PPO stores in its rollout buffer when the filter changes the action.
LEARN_FROM = ("policy", "executed")
#: How the training envs are vectorized (``"auto"``: subprocesses when ``n_envs > 1``).
VEC_ENV_KINDS = ("auto", "dummy", "subproc")
#: Multiprocessing start methods accepted for ``SubprocVecEnv`` (``None``: SB3's default).
START_METHODS = (None, "fork", "forkserver", "spawn")
#: Smallest values of TrainConfig's int fields.
INT_LOWS = {
    "total_timesteps": 1,
    "n_envs": 1,
    "seed": 0,
    "n_static": 0,
    "n_dynamic": 0,
    "max_episode_steps": 1,
    "n_steps": 1,
    "batch_size": 2,
    "n_epochs": 1,
    "checkpoint_freq": 0,
    "torch_threads": 1,
}
#: Bounds of TrainConfig's real fields (:func:`~zcbf_gym.common.validation.check_real`).
REAL_BOUNDS: dict[str, Mapping[str, Any]] = {
    "learning_rate": POSITIVE,
    "gamma": {"low": 0.0, "high": 1.0, "low_inclusive": False},
    "gae_lambda": {"low": 0.0, "high": 1.0},
    "clip_range": POSITIVE,
    "ent_coef": NON_NEGATIVE,
}


@dataclass(frozen=True)
class TrainConfig:
    """One stable-baselines3 PPO run on ``zcbf_gym/Navigation-v0`` with random scenarios.

    The safety filter (:class:`~zcbf_gym.wrappers.SafetyFilterWrapper`) sits between the
    policy and the env. What PPO learns from when the filter changes the action is a real
    choice, selected by ``learn_from``:

    - ``"policy"`` (default): the rollout buffer stores the action the policy *sampled*
      and its log-probability. The filter is then simply part of the environment's
      dynamics from PPO's point of view, so the update stays exactly on-policy (the
      importance ratio is that of the action that was drawn). The price: the policy never
      sees the correction, so it must learn from rewards alone that unsafe-looking actions
      are pointless (they are overridden), and it may keep proposing them, leaving the
      filter to do the work (high intervention rate at deployment).
    - ``"executed"``: the rollout buffer stores the filter's *executed* action
      (``info["filter_action_safe"]``) wherever it differs from the sampled one, with its
      log-probability recomputed under the policy that collected the rollout
      (:class:`~zcbf_gym.training.executed_ppo.ExecutedActionPPO`). The policy is then
      pushed toward the safe actions themselves (it learns the correction, so it needs
      the filter less), but those actions were not drawn from the policy: the advantage
      estimates and importance ratios are off-policy (biased), and an executed action far
      in the Gaussian's tail gets a very small old log-probability, which PPO's ratio
      clipping has to contain.

    Args:
        filter_method: a registered filter method
            (:func:`~zcbf_gym.control.methods.filter_method_names`, plugins included);
            ``"none"`` trains without a wrapper (the unfiltered baseline; its throughput is
            the bare env's).
        learn_from: one of ``LEARN_FROM`` (see above); ``"executed"`` needs a filter.
        total_timesteps: env steps to train for (summed over the envs), >= 1.
        n_envs: parallel envs, >= 1.
        seed: seed of PPO (torch, action noise) and of the envs (env ``i`` gets
            ``seed + i``), >= 0.
        n_static: static obstacles per random scenario, >= 0.
        n_dynamic: moving obstacles per random scenario, >= 0.
        arena_size: ``(width, height)`` [m] of the random arena (obstacle density is
            ``(n_static + n_dynamic) / (width * height)``).
        max_episode_steps: time limit of an episode in control steps (0.1 s each), >= 1.
        n_steps: steps per env per rollout (PPO's ``n_steps``), >= 1; the rollout has
            ``n_steps * n_envs`` >= 2 steps.
        batch_size: PPO minibatch size, in ``[2, n_steps * n_envs]``.
        n_epochs: PPO epochs per rollout, >= 1.
        learning_rate: Adam step size, > 0.
        gamma: discount factor, in ``(0, 1]``.
        gae_lambda: GAE parameter, in ``[0, 1]``.
        clip_range: PPO ratio clipping, > 0.
        ent_coef: entropy bonus weight, >= 0.
        checkpoint_freq: save a checkpoint every this many env steps (summed over envs);
            0 saves none.
        vec_env: one of ``VEC_ENV_KINDS``.
        start_method: ``SubprocVecEnv`` start method, one of ``START_METHODS`` (``None``:
            SB3's default, ``forkserver`` on Linux).
        tensorboard: write TensorBoard event files.
        progress_bar: show SB3's progress bar (needs ``tqdm`` and ``rich``).
        torch_threads: threads torch may use in this process (1 avoids oversubscribing a
            small machine whose cores already run the env workers), >= 1.
        device: torch device for the policy (``"cpu"`` is fastest for MLP policies).
    """

    filter_method: str = "cbf-zone"
    learn_from: str = "policy"
    total_timesteps: int = 200_000
    n_envs: int = 2
    seed: int = 0
    n_static: int = 10
    n_dynamic: int = 2
    arena_size: tuple[float, float] = (10.0, 10.0)
    max_episode_steps: int = 600
    n_steps: int = 1024
    batch_size: int = 64
    n_epochs: int = 10
    learning_rate: float = 3e-4
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.0
    checkpoint_freq: int = 50_000
    vec_env: str = "auto"
    start_method: str | None = None
    tensorboard: bool = True
    progress_bar: bool = True
    torch_threads: int = 1
    device: str = "cpu"

    def __post_init__(self) -> None:
        _choice("filter_method", self.filter_method, filter_method_names())
        _choice("learn_from", self.learn_from, LEARN_FROM)
        _choice("vec_env", self.vec_env, VEC_ENV_KINDS)
        _choice("start_method", self.start_method, START_METHODS)
        if self.learn_from == "executed" and self.filter_method == "none":
            raise ValueError(
                "TrainConfig.learn_from='executed' needs a safety filter "
                "(filter_method other than 'none'): without one the executed action is the "
                "policy's"
            )
        ints = {name: {"low": low} for name, low in INT_LOWS.items()}
        check_typed_fields(self, {**ints, **REAL_BOUNDS})
        rollout = self.n_steps * self.n_envs
        if rollout < 2:
            raise ValueError(f"TrainConfig.n_steps * n_envs must be >= 2, got {rollout}")
        if self.batch_size > rollout:
            raise ValueError(
                f"TrainConfig.batch_size must be in [2, n_steps * n_envs] = [2, {rollout}], "
                f"got {self.batch_size}"
            )
        check_str("TrainConfig", "device", self.device, empty=False)
        self._check_arena()

    def _check_arena(self) -> None:
        arena = check_reals("TrainConfig", "arena_size", self.arena_size, 2)
        object.__setattr__(self, "arena_size", arena)
        # The generator knows whether the obstacles fit; its messages name its fields.
        from zcbf_gym.envs.generator import GeneratorConfig

        GeneratorConfig(**self.generator_settings())

    def generator_settings(self) -> dict[str, Any]:
        """The random-scenario settings passed to the env (``gym.make`` keywords)."""
        return {
            "n_static": self.n_static,
            "n_dynamic": self.n_dynamic,
            "arena_size": self.arena_size,
        }

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready fields (``arena_size`` as a list)."""
        data = dataclasses.asdict(self)
        data["arena_size"] = list(self.arena_size)
        return data

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrainConfig:
        """Inverse of :meth:`to_dict`; unknown keys raise :class:`ValueError`."""
        names = {f.name for f in dataclasses.fields(cls)}
        check_known_keys("", "TrainConfig", data, names, what="fields")
        values = dict(data)
        if "arena_size" in values:
            values["arena_size"] = tuple(values["arena_size"])
        return cls(**values)


def _choice(name: str, value: Any, allowed: tuple[str | None, ...]) -> None:
    """:func:`check_choice` of a TrainConfig field; ``None`` passes where it is allowed."""
    if value is not None or None not in allowed:
        check_choice("TrainConfig", name, value, allowed)  # type: ignore[arg-type]
