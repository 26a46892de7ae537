"""The shared TriCoD actor as plain numpy: what an agent process runs, without importing torch.

``export(checkpoint)`` (torch, once, at training time or ``bench export-actor``) writes the actor's
weights next to the checkpoint as ``<name>.actor.npz``: the local MLP (tanh layers) and the action
head, the observation layout, and the SHA-256 of the checkpoint it came from.  ``NumpyActor``
computes the same masked softmax as ``MaskedCTDEPolicy.action_probs`` in float32 (same argmax,
probabilities within 1e-6: ``tests/agents/test_numpy_actor.py``); an agent loads it only while the
checkpoint's hash still matches, so a retrained checkpoint never runs with stale weights.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np

from agents.interface import Policy
from world.provenance import note as note_read
from world.actions import N_ACTIONS
from world.typed_config import ConfigError

MASKED_LOGIT = -1e8  # as agents.ctde


def actor_file(checkpoint: str | Path) -> Path:
    p = Path(checkpoint)
    return p.with_name(p.stem + ".actor.npz")


def sha256(path: str | Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def export(checkpoint: str | Path, policy) -> Path:
    """Write ``<checkpoint>.actor.npz`` from the TriCoD policy (``agents.ctde.MaskedCTDEPolicy``, torch)
    loaded from ``checkpoint``."""
    from torch import nn

    ck = Path(checkpoint)
    if not all(hasattr(policy, a) for a in ("mlp_extractor", "action_net", "local_dim", "global_dim")):
        raise ConfigError(f"checkpoint {ck}: not a TriCoD policy ({type(policy).__name__})")
    layers = [m for m in policy.mlp_extractor.pi if isinstance(m, nn.Linear)]
    if len(layers) != len([m for m in policy.mlp_extractor.pi if isinstance(m, nn.Tanh)]):
        raise ConfigError(f"checkpoint {ck}: the actor is not a stack of Linear + Tanh layers")
    arrays = {}
    for i, lin in enumerate([*layers, policy.action_net]):
        arrays[f"w{i}"] = lin.weight.detach().cpu().numpy().astype(np.float32)
        arrays[f"b{i}"] = lin.bias.detach().cpu().numpy().astype(np.float32)
    out = actor_file(ck)
    np.savez(out, n_layers=np.int64(len(layers) + 1), local_dim=np.int64(policy.local_dim),
             global_dim=np.int64(policy.global_dim), source_sha256=np.array(sha256(ck)), **arrays)
    return out


class NumpyActor(Policy):
    """The actor of a checkpoint, run on one CAV's local observation (K x 6), mask optional."""

    name = "tricod"

    def __init__(self, path: str | Path, checkpoint: str | Path | None = None):
        self.path = Path(path)
        try:
            note_read(self.path)
            with np.load(self.path) as z:
                n = int(z["n_layers"])
                self.weights = [(z[f"w{i}"], z[f"b{i}"]) for i in range(n)]
                self.local_dim, self.global_dim = int(z["local_dim"]), int(z["global_dim"])
                self.source = str(z["source_sha256"])
        except (OSError, KeyError, ValueError) as exc:
            raise ConfigError(f"actor file {self.path}: not an exported actor ({type(exc).__name__}: {exc})") from None
        if self.weights[0][0].shape[1] != self.local_dim or self.weights[-1][0].shape[0] != N_ACTIONS:
            raise ConfigError(f"actor file {self.path}: layer shapes do not fit {self.local_dim} inputs and "
                              f"{N_ACTIONS} actions")
        self.checkpoint = Path(checkpoint) if checkpoint else None

    @classmethod
    def for_checkpoint(cls, checkpoint: str | Path) -> "NumpyActor | None":
        """The exported actor of ``checkpoint`` if there is one made from this very file, else None."""
        f = actor_file(checkpoint)
        if not f.is_file():
            return None
        actor = cls(f, checkpoint)
        return actor if actor.source == sha256(checkpoint) else None

    def reset(self, seed=None) -> None:
        pass

    def probs(self, obs: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
        x = np.asarray(obs, dtype=np.float32).reshape(-1)
        if x.size != self.local_dim:
            raise ConfigError(f"actor {self.path}: expects {self.local_dim} local features, "
                              f"the observation has {x.size}")
        for w, b in self.weights[:-1]:
            x = np.tanh(w @ x + b)
        w, b = self.weights[-1]
        logits = w @ x + b
        if mask is not None:
            logits = np.where(np.asarray(mask) > 0.5, logits, np.float32(MASKED_LOGIT))
        z = logits - logits.max()
        e = np.exp(z)
        return (e / e.sum()).astype(float)
