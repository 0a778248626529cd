"""Reading a stable-baselines3 model file's policy without unpickling anything.

An SB3 ``.zip`` holds ``data`` (JSON: the algorithm's settings; its classes, spaces and schedules as
base64 cloudpickles under ``":serialized:"``), ``policy.pth`` (the network's state dict) and the
optimisers' state. SB3's own ``load`` unpickles ``data``'s serialized entries, so a model file from
elsewhere can run any code it likes on load. Here nothing of the file is unpickled: only the plain
JSON field ``policy_kwargs`` of ``data`` is read (a pickled one is refused), the weights with
``torch.load(weights_only=True)`` (tensors and plain containers only), and the policy is rebuilt from
what cellplan itself knows: the algorithm (``config.json``) and the observation and action spaces
(the env rebuilt from ``config.json``). The result is SB3's own policy object (``predict``,
``observation_space``), in evaluation mode.
"""

from __future__ import annotations

import io
import json
import os
import zipfile
from pathlib import Path

#: The ``data`` key SB3 puts on an entry it pickled.
SERIALIZED = ":serialized:"


class ModelFileError(ValueError):
    """A model file that is no SB3 model, holds pickled settings, or whose weights do not fit."""


def read_archive(path: str | os.PathLike) -> tuple[dict, dict]:
    """(``policy_kwargs``, the ``policy.pth`` state dict) of an SB3 model file, neither unpickled;
    ``ModelFileError`` naming the file when it is not such a file or its ``policy_kwargs`` are pickled."""
    import torch

    path = Path(path)
    try:
        with zipfile.ZipFile(path) as archive:
            names = set(archive.namelist())
            for entry in ("data", "policy.pth"):
                if entry not in names:
                    raise ModelFileError(f"{path}: not a stable-baselines3 model (no {entry!r} entry)")
            data = json.loads(archive.read("data"))
            weights = archive.read("policy.pth")
    except (zipfile.BadZipFile, OSError, EOFError) as exc:
        raise ModelFileError(f"{path}: not a readable stable-baselines3 model ({type(exc).__name__}: {exc})") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ModelFileError(f"{path}: its 'data' entry is not JSON ({exc})") from None
    if not isinstance(data, dict):
        raise ModelFileError(f"{path}: its 'data' entry is not a JSON object")
    kwargs = data.get("policy_kwargs") or {}
    if not isinstance(kwargs, dict) or _pickled(kwargs):
        raise ModelFileError(f"{path}: its policy_kwargs are pickled (custom classes); cellplan loads only models "
                             "whose policy settings are plain JSON, as train_policy.py writes them")
    if isinstance(data.get("use_sde"), bool):  # PPO hands use_sde to its policy beside policy_kwargs
        kwargs = {"use_sde": data["use_sde"], **kwargs}
    try:
        state = torch.load(io.BytesIO(weights), map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises UnpicklingError for objects, RuntimeError for broken bytes
        raise ModelFileError(f"{path}: policy.pth is not a plain state dict ({type(exc).__name__}: "
                             f"{' '.join(str(exc).split())[:160]})") from None
    if not isinstance(state, dict):
        raise ModelFileError(f"{path}: policy.pth is not a state dict")
    return kwargs, state


def _pickled(value) -> bool:
    if isinstance(value, dict):
        return SERIALIZED in value or any(_pickled(v) for v in value.values())
    if isinstance(value, list):
        return any(_pickled(v) for v in value)
    return False


def build_policy(algorithm, policy_kwargs: dict, state: dict, observation_space, action_space):
    """SB3's policy of ``algorithm`` (an SB3 class: ``learning.training.algorithm_class``) for these
    spaces (``MultiInputPolicy`` for a Dict observation, else ``MlpPolicy``), with ``policy_kwargs``
    and the weights ``state`` loaded exactly; ``ModelFileError`` (without a file name: the caller
    adds it) when they do not fit or are not finite."""
    import torch
    from gymnasium import spaces

    algo = algorithm.__name__
    cls = algorithm.policy_aliases["MultiInputPolicy" if isinstance(observation_space, spaces.Dict)
                                               else "MlpPolicy"]
    try:
        policy = cls(observation_space, action_space, lambda _: 0.0, **policy_kwargs)
    except (TypeError, ValueError, KeyError) as exc:
        raise ModelFileError(f"policy_kwargs {policy_kwargs} do not build a {algo} policy ({exc})") from None
    try:
        policy.load_state_dict(state)
    except (RuntimeError, TypeError, KeyError) as exc:
        first = " ".join(str(exc).split())[:200]
        raise ModelFileError(f"its weights do not fit a {algo} {cls.__name__} for these spaces ({first})") from None
    bad = [k for k, v in state.items() if isinstance(v, torch.Tensor) and v.is_floating_point()
           and not bool(torch.isfinite(v).all())]
    if bad:
        raise ModelFileError(f"non-finite (NaN or infinite) weights in {', '.join(bad[:3])}")
    policy.set_training_mode(False)
    return policy
