"""stable-baselines3 callbacks of ``avnsi-gym train`` (imported with SB3, when a training starts).

Every file they write is replaced atomically (a temporary file beside it, then a rename), so a run killed at
any moment leaves the previous checkpoint, evaluation log and best model whole.
"""

from __future__ import annotations

import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback, EvalCallback

from avnsi_gym.experiments.io import atomic_path, atomic_write

#: SB3's EvalCallback writes its log in place here; the run's ``evaluations.npz`` is replaced from it
_EVAL_SCRATCH = ".eval-scratch"


class AtomicCheckpoint(CheckpointCallback):
    """CheckpointCallback whose model and VecNormalize files are written atomically."""

    def __init__(self, save: Callable[[Any, Path], Any], save_vecnormalize: Callable[[Any, Path], Any], **kwargs):
        super().__init__(save_vecnormalize=True, **kwargs)
        self._save, self._save_vn = save, save_vecnormalize

    def _on_step(self) -> bool:
        if self.n_calls % self.save_freq == 0:
            self.save_now()
        return True

    def save_now(self) -> None:
        self._save(self.model, Path(self._checkpoint_path(extension="zip")))
        vn = self.model.get_vec_normalize_env()
        if vn is not None:
            self._save_vn(vn, Path(self._checkpoint_path("vecnormalize_", extension="pkl")))


class AtomicEval(EvalCallback):
    """EvalCallback that writes ``evaluations.npz`` and ``best_model.zip`` in ``folder`` atomically."""

    def __init__(self, eval_env: Any, folder: Path, **kwargs):
        super().__init__(eval_env, log_path=str(folder / _EVAL_SCRATCH), best_model_save_path=None, **kwargs)
        self.folder = Path(folder)

    def _on_step(self) -> bool:
        best, n_evals = self.best_mean_reward, len(self.evaluations_timesteps)
        go_on = super()._on_step()
        if len(self.evaluations_timesteps) > n_evals:
            log = {
                "timesteps": self.evaluations_timesteps,
                "results": self.evaluations_results,
                "ep_lengths": self.evaluations_length,
            }
            atomic_write(self.folder / "evaluations.npz", lambda fh: np.savez(fh, **log))
        if self.best_mean_reward > best:
            with atomic_path(self.folder / "best_model.zip") as tmp:
                self.model.save(str(tmp))
        return go_on

    def _on_training_end(self) -> None:
        shutil.rmtree(self.folder / _EVAL_SCRATCH, ignore_errors=True)


class LearningCurve(BaseCallback):
    """Training episode returns (from Monitor) against the step counter, appended to ``curve``, and a tqdm bar."""

    def __init__(self, curve: list, total: int, progress: bool):
        super().__init__()
        self.curve, self.total, self.progress = curve, total, progress
        self.bar = None

    def _on_training_start(self) -> None:
        if self.progress:
            from tqdm.auto import tqdm

            self.bar = tqdm(total=self.total, initial=self.model.num_timesteps, unit="step", desc="train")

    def _on_step(self) -> bool:
        for info in self.locals.get("infos", []):
            ep = info.get("episode")
            if ep is not None:
                self.curve.append((int(self.num_timesteps), float(ep["r"]), int(ep["l"])))
        if self.bar is not None:
            self.bar.n = min(self.num_timesteps, self.total)
            if self.n_calls % 50 == 0:
                self.bar.refresh()
        return True

    def _on_training_end(self) -> None:
        if self.bar is not None:
            self.bar.n = min(self.num_timesteps, self.total)
            self.bar.close()


#: the parameters of an actor-critic policy that belong to its critic (SB3's names; a PushWeightPolicy's too)
CRITIC_PREFIXES = ("mlp_extractor.value_net.", "value_net.")


class CriticWarmup(BaseCallback):
    """Until ``steps`` env steps, the policy's actor parameters (all but :data:`CRITIC_PREFIXES`) are frozen: PPO's
    updates then fit the value network alone (a frozen parameter gets no gradient, so Adam leaves it and its moments
    as they are). Checked before every update; a run resumed past ``steps`` trains everything from the start."""

    def __init__(self, steps: int):
        super().__init__()
        self.steps = int(steps)

    def actor_parameters(self) -> list[Any]:
        return [p for name, p in self.model.policy.named_parameters() if not name.startswith(CRITIC_PREFIXES)]

    def _set(self) -> None:
        frozen = self.num_timesteps <= self.steps  # the update after the rollout that reached `steps` still is
        for p in self.actor_parameters():
            p.requires_grad_(not frozen)

    def _on_training_start(self) -> None:
        self._set()

    def _on_rollout_end(self) -> None:  # PPO updates after each rollout
        self._set()

    def _on_step(self) -> bool:
        return True

    def _on_training_end(self) -> None:
        for p in self.actor_parameters():
            p.requires_grad_(True)
