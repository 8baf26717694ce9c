"""The pickle-free policy format on disk: ``policy.json`` and ``weights.npz``, read and checked strictly.

:func:`policy_file` finds a policy's ``policy.json`` (and refuses a zip, never opening it),
:func:`read_policy_json` validates its structure, types and values with the model :func:`policy_model`
(bounded sizes; the network's shape must match the observation and action this reader implements; every
problem at once, each with its key path, unknown keys refused), and
:func:`read_weights` checks the ``.npz`` archive (SHA-256, members, declared sizes,
compression) before numpy reads it with ``allow_pickle=False``, then every array's dtype,
shape and values. :mod:`controllers.policy` builds the :class:`~controllers.policy.Policy`
from what these return.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import zipfile
from pathlib import Path
from typing import Literal

import numpy as np

from fmikit.errors import QuadcosimError

FORMAT = "quadcosim-policy"
VERSION = 1
POLICY_FILE = "policy.json"
WEIGHTS_FILE = "weights.npz"

#: names of the observation entries, in order
OBS_NAMES = ("ex", "ey", "vx", "vy", "sin_phi", "cos_phi", "omega", "int_ex", "int_ey", "prev_a1",
             "prev_a2")
OBS_DIM = len(OBS_NAMES)
#: the tracking observation: the goal-relative features plus the reference's velocity and acceleration
TRACKING_OBS_NAMES = OBS_NAMES + ("vx_ref", "vy_ref", "ax_ref", "ay_ref")
#: the feature lists this reader implements (the network's input size follows the list)
FEATURE_SETS = (OBS_NAMES, TRACKING_OBS_NAMES)
#: action dimension: the two motor thrusts
ACTION_DIM = 2
ACTIVATIONS = {"tanh": np.tanh, "relu": lambda z: np.maximum(z, 0.0)}

#: bounds of what a policy file may hold
MAX_JSON_BYTES = 1_000_000
MAX_WEIGHTS_BYTES = 64_000_000
MAX_LAYERS = 16
MAX_WIDTH = 4096
MAX_PARAMETERS = 4_000_000
MAX_COMPRESSION_RATIO = 200


class PolicyFormatError(QuadcosimError, ValueError):
    """A policy file is missing, not in the pickle-free format, or invalid (names the file and key)."""


def _plain_json(v, where: str, problems: list, depth=0):
    """Free-form sections hold only JSON scalars, lists and objects (bounded depth, finite numbers)."""
    if depth > 20:
        problems.append(f"{where}: nested too deeply")
    elif isinstance(v, dict):
        for k, x in v.items():
            _plain_json(x, f"{where}.{k}", problems, depth + 1)
    elif isinstance(v, list):
        for i, x in enumerate(v):
            _plain_json(x, f"{where}[{i}]", problems, depth + 1)
    elif isinstance(v, float) and not math.isfinite(v):
        problems.append(f"{where}: not a finite number")


def _section_models():
    """The models of the sections of ``policy.json`` (weights, network, observation, action)."""
    from pydantic import field_validator

    from fmikit.validation import Num, StrictModel, Text, invalid, short_repr

    class _Weights(StrictModel):
        file: Text
        sha256: Text

        @field_validator("file")
        @classmethod
        def _beside(cls, v):
            if v != WEIGHTS_FILE:
                raise invalid(f"must be {WEIGHTS_FILE!r} (beside {POLICY_FILE}), got {short_repr(v)}")
            return v

        @field_validator("sha256")
        @classmethod
        def _hex(cls, v):
            if not (len(v) == 64 and all(c in "0123456789abcdef" for c in v)):
                raise invalid(f"expected 64 lower-case hex digits, got {short_repr(v)}")
            return v


    class _Network(StrictModel):
        layer_sizes: list
        activation: Literal[tuple(ACTIVATIONS)]

        @field_validator("layer_sizes")
        @classmethod
        def _sizes(cls, v):
            if not (2 <= len(v) <= MAX_LAYERS + 1 and all(isinstance(n, int) and not isinstance(n, bool)
                                                            and 1 <= n <= MAX_WIDTH for n in v)):
                raise invalid(f"expected 2 to {MAX_LAYERS + 1} integers in 1..{MAX_WIDTH}, got {short_repr(v)}")
            n_par = sum(a * b + b for a, b in zip(v[:-1], v[1:]))
            if n_par > MAX_PARAMETERS:
                raise invalid(f"{n_par} parameters, more than the limit {MAX_PARAMETERS}")
            return v


    class _Observation(StrictModel):
        features: list[Text] | None = None
        dtype: Literal["float32"] = "float32"
        error_clip: Num | None = None
        integral_radius: Num | None = None
        integral_limit: Num | None = None
        velocity_scale: Num | None = None
        rate_scale: Num | None = None
        bound: Num | None = None
        accel_scale: Num | None = None
        accel_limit: Num | None = None

        @field_validator("features")
        @classmethod
        def _implemented(cls, v):
            if v is not None and tuple(v) not in FEATURE_SETS:
                raise invalid(f"this reader implements exactly {list(OBS_NAMES)} or {list(TRACKING_OBS_NAMES)}, "
                                      f"got {short_repr(v)}")
            return v


    class _Action(StrictModel):
        mapping: Literal["motor_thrusts"]
        clip: list
        motor_max: Num
        arm_length: Num

        @field_validator("clip")
        @classmethod
        def _unit(cls, v):
            if v != [-1.0, 1.0]:
                raise invalid(f"expected [-1.0, 1.0], got {short_repr(v)}")
            return v

    return _Weights, _Network, _Observation, _Action


@functools.cache
def policy_model():
    """The model of ``policy.json`` (:func:`read_policy_json`): its structure, types and values; the network's
    shape against the observation and action this reader implements (a cross-key check); ``env`` and
    ``provenance`` free-form JSON. Built on first use: this module is imported at start-up (its constants), and
    pydantic costs start-up time."""
    from pydantic import model_validator

    from fmikit.validation import Num, StrictModel, cross_key

    _Weights, _Network, _Observation, _Action = _section_models()

    class PolicyJson(StrictModel):
        """``policy.json``: its structure, types and values; the network's shape against the observation and
        action this reader implements (a cross-key check). ``env`` and ``provenance`` are free-form JSON."""

        format: Literal[FORMAT]
        version: Literal[VERSION]
        weights: _Weights
        network: _Network
        observation: _Observation
        action: _Action
        sample_period: Num
        env: dict = {}
        provenance: dict = {}

        @model_validator(mode="after")
        def _cross_keys(self):
            problems: list[str] = []
            for sec in ("env", "provenance"):
                _plain_json(getattr(self, sec), sec, problems)
            sizes = self.network.layer_sizes
            n_obs = len(self.observation.features) if self.observation.features is not None else OBS_DIM
            if sizes[0] != n_obs:
                problems.append(f"network.layer_sizes[0]: the observation has {n_obs} entries, got {sizes[0]}")
            if sizes[-1] != ACTION_DIM:
                problems.append(f"network.layer_sizes[-1]: the action has {ACTION_DIM} entries, got {sizes[-1]}")
            if problems:
                raise cross_key(problems)
            return self

    return PolicyJson


def _reject_constant(name):
    raise ValueError(f"{name} is not valid JSON")


def policy_file(path) -> Path:
    """The ``policy.json`` of a policy folder (or the file itself); PolicyFormatError if there is none."""
    p = Path(path)
    if not p.exists():
        raise PolicyFormatError(f"policy: {str(p)!r} does not exist")
    if p.is_dir():
        f = p / POLICY_FILE
        if not f.is_file():
            raise PolicyFormatError(f"policy: {str(p)!r} is a folder without {POLICY_FILE} "
                                    f"(not a policy in the pickle-free format)")
        return f
    if not p.is_file():
        raise PolicyFormatError(f"policy: {str(p)!r} is not a file or folder")
    with open(p, "rb") as fh:
        head = fh.read(4)
    if head.startswith(b"PK"):
        raise PolicyFormatError(
            f"policy: {str(p)!r} is a zip archive (a stable-baselines3 policy?), which may run code when "
            f"loaded and is never opened here; convert a zip you trust with `quadcosim import-policy "
            f"{p.name} --out DIR --trust` and give DIR")
    if p.suffix != ".json":
        raise PolicyFormatError(f"policy: {str(p)!r} is not a policy folder or its {POLICY_FILE}")
    return p


def read_policy_json(f: Path) -> dict:
    """Parse and validate ``policy.json`` (structure and types; the weights are checked by :func:`load_policy`)."""
    size = f.stat().st_size
    if size > MAX_JSON_BYTES:
        raise PolicyFormatError(f"{f}: {size} bytes, more than the limit of {MAX_JSON_BYTES}")
    raw = f.read_bytes()
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise PolicyFormatError(f"{f}: not UTF-8 text (byte {e.start}: {raw[e.start:e.start + 1]!r})") from None
    try:
        data = json.loads(text, parse_constant=_reject_constant)
    except (ValueError, RecursionError) as e:
        raise PolicyFormatError(f"{f}: invalid JSON: {str(e)[:200]}") from None
    if not isinstance(data, dict):
        raise PolicyFormatError(f"{f}: expected a JSON object, got {type(data).__name__}")
    from fmikit.validation import check

    _model, problems = check(policy_model(), data)
    if problems:
        raise PolicyFormatError(f"{f}: " + "; ".join(problems))
    return data


def _check_npy_header(f: Path, z: zipfile.ZipFile, info: zipfile.ZipInfo, shape: tuple) -> None:
    """Refuse a member whose .npy header declares another shape or dtype before numpy allocates it (a header
    can declare 160 TiB in a few bytes: numpy would try to allocate that, a MemoryError)."""
    fmt = np.lib.format
    try:
        with z.open(info) as m:
            version = fmt.read_magic(m)
            read = fmt.read_array_header_1_0 if version == (1, 0) else fmt.read_array_header_2_0
            declared, _fortran, dtype = read(m)
    except (ValueError, SyntaxError, OSError, EOFError, zipfile.BadZipFile) as e:  # (a malformed header dict)
        raise PolicyFormatError(f"{f}: member {info.filename}: not a .npy array ({str(e)[:200]})") from None
    if tuple(declared) != tuple(shape) or dtype not in (np.float32, np.float64):
        raise PolicyFormatError(f"{f}: member {info.filename} declares shape {tuple(declared)} and dtype {dtype}, "
                                f"expected shape {tuple(shape)} (network.layer_sizes) and dtype float32 or float64")


def read_weights(f: Path, sizes: list[int], sha: str) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Check the archive (members, sizes, compression) before numpy reads it, then every array."""
    if not f.is_file():
        raise PolicyFormatError(f"{f}: missing (the weights of the policy beside it)")
    size = f.stat().st_size
    if size > MAX_WEIGHTS_BYTES:
        raise PolicyFormatError(f"{f}: {size} bytes, more than the limit of {MAX_WEIGHTS_BYTES}")
    raw = f.read_bytes()
    if hashlib.sha256(raw).hexdigest() != sha:
        raise PolicyFormatError(f"{f}: SHA-256 differs from weights.sha256 in {POLICY_FILE}")
    n = len(sizes) - 1
    expected = {}
    for i in range(n):
        expected[f"W{i}"] = (sizes[i + 1], sizes[i])
        expected[f"b{i}"] = (sizes[i + 1],)
    try:
        with zipfile.ZipFile(f) as z:
            infos = z.infolist()
            names = [i.filename for i in infos]
            if sorted(names) != sorted(k + ".npy" for k in expected):
                raise PolicyFormatError(f"{f}: expected the members {sorted(k + '.npy' for k in expected)}, "
                                        f"got {names[:20]!r}")
            for i in infos:
                limit = 8 * math.prod(expected[i.filename[:-4]]) + 4096
                if i.file_size > limit or i.file_size > MAX_COMPRESSION_RATIO * max(i.compress_size, 1) + 4096:
                    raise PolicyFormatError(f"{f}: member {i.filename} declares {i.file_size} bytes, more than "
                                            f"its shape allows")
                _check_npy_header(f, z, i, expected[i.filename[:-4]])
    except zipfile.BadZipFile as e:
        raise PolicyFormatError(f"{f}: not an .npz archive ({e})") from None
    try:
        with np.load(f, allow_pickle=False) as npz:
            arrays = {k: npz[k] for k in expected}
    except (ValueError, OSError, EOFError, KeyError, MemoryError) as e:
        raise PolicyFormatError(f"{f}: cannot read the arrays: {str(e)[:200] or type(e).__name__}") from None
    for k, shape in expected.items():
        a = arrays[k]
        if a.dtype not in (np.float32, np.float64):
            raise PolicyFormatError(f"{f}: {k}: dtype {a.dtype}, expected float32 or float64")
        if a.shape != shape:
            raise PolicyFormatError(f"{f}: {k}: shape {a.shape}, expected {shape} from network.layer_sizes")
        if not np.all(np.isfinite(a)):
            raise PolicyFormatError(f"{f}: {k}: holds non-finite values (NaN or inf)")
    return [arrays[f"W{i}"] for i in range(n)], [arrays[f"b{i}"] for i in range(n)]
