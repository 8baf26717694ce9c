"""The pickle-free policy format on disk: ``policy.json`` and ``weights.npz``, read and checked strictly.

:func:`policy_file` finds a policy's ``policy.json`` (and refuses a zip, never opening it),
:func:`read_policy_json` validates its structure, types and values (bounded sizes; the
network's shape must match the observation and action this reader implements), and
:func:`read_weights` checks the ``.npz`` archive (SHA-256, members, declared sizes,
compression) before numpy reads it with ``allow_pickle=False``, then every array's dtype,
shape and values. :mod:`controllers.policy` builds the :class:`~controllers.policy.Policy`
from what these return.
"""

from __future__ import annotations

import hashlib
import json
import math
import zipfile
from pathlib import Path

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


_TOP_KEYS = {"format": str, "version": int, "weights": dict, "network": dict, "observation": dict,
             "action": dict, "sample_period": float, "env": dict, "provenance": dict}
_REQUIRED = ("format", "version", "weights", "network", "observation", "action", "sample_period")
_SECTION_KEYS = {
    "weights": {"file": str, "sha256": str},
    "network": {"layer_sizes": list, "activation": str},
    "observation": {"features": list, "dtype": str, "error_clip": float, "integral_radius": float,
                    "integral_limit": float, "velocity_scale": float, "rate_scale": float, "bound": float,
                    "accel_scale": float, "accel_limit": float},
    "action": {"mapping": str, "clip": list, "motor_max": float, "arm_length": float},
}


def _type_ok(v, t) -> bool:
    if t is float:
        return isinstance(v, (int, float)) and not isinstance(v, bool)
    if t is int:
        return isinstance(v, int) and not isinstance(v, bool)
    return isinstance(v, t)


def _tname(t) -> str:
    return {float: "a number", int: "an integer", str: "a string", list: "a list", dict: "an object"}[t]


def _check_keys(obj: dict, allowed: dict, where: str, problems: list, required=None):
    for k in obj:
        if k not in allowed:
            problems.append(f"{where}{k}: unknown key (known: {', '.join(allowed)})")
    for k, t in allowed.items():
        if k in obj and not _type_ok(obj[k], t):
            problems.append(f"{where}{k}: expected {_tname(t)}, got {type(obj[k]).__name__} {obj[k]!r:.60}")
    for k in (allowed if required is None else required):
        if k not in obj:
            problems.append(f"{where}{k}: missing")


def _plain_json(v, where: str, problems: list, depth=0):
    """Free-form sections hold only JSON scalars, lists and objects (bounded depth)."""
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
    problems: list[str] = []
    _check_keys(data, _TOP_KEYS, "", problems, _REQUIRED)
    if problems:
        raise PolicyFormatError(f"{f}: " + "; ".join(problems))
    if data["format"] != FORMAT:
        problems.append(f"format: expected {FORMAT!r}, got {data['format']!r}")
    if data["version"] != VERSION:
        problems.append(f"version: this reader knows version {VERSION}, got {data['version']!r}")
    for sec, keys in _SECTION_KEYS.items():
        _check_keys(data[sec], keys, f"{sec}.", problems, () if sec == "observation" else None)
    for sec in ("env", "provenance"):
        _plain_json(data.get(sec, {}), sec, problems)
    if problems:
        raise PolicyFormatError(f"{f}: " + "; ".join(problems))
    w, net, obs, act = data["weights"], data["network"], data["observation"], data["action"]
    if w["file"] != WEIGHTS_FILE:
        problems.append(f"weights.file: must be {WEIGHTS_FILE!r} (beside {POLICY_FILE}), got {w['file']!r}")
    if not (len(w["sha256"]) == 64 and all(c in "0123456789abcdef" for c in w["sha256"])):
        problems.append(f"weights.sha256: expected 64 lower-case hex digits, got {w['sha256']!r:.80}")
    sizes = net["layer_sizes"]
    if not (2 <= len(sizes) <= MAX_LAYERS + 1 and all(_type_ok(n, int) and 1 <= n <= MAX_WIDTH for n in sizes)):
        problems.append(f"network.layer_sizes: expected 2 to {MAX_LAYERS + 1} integers in 1..{MAX_WIDTH}, "
                        f"got {sizes!r:.120}")
    else:
        n_par = sum(a * b + b for a, b in zip(sizes[:-1], sizes[1:]))
        if n_par > MAX_PARAMETERS:
            problems.append(f"network.layer_sizes: {n_par} parameters, more than the limit {MAX_PARAMETERS}")
        n_obs = len(obs["features"]) if isinstance(obs.get("features"), list) else OBS_DIM
        if sizes[0] != n_obs:
            problems.append(f"network.layer_sizes[0]: the observation has {n_obs} entries, got {sizes[0]}")
        if sizes[-1] != ACTION_DIM:
            problems.append(f"network.layer_sizes[-1]: the action has {ACTION_DIM} entries, got {sizes[-1]}")
    if net["activation"] not in ACTIVATIONS:
        problems.append(f"network.activation: expected one of {', '.join(ACTIVATIONS)}, got {net['activation']!r}")
    if "features" in obs and tuple(obs["features"]) not in FEATURE_SETS:
        problems.append(f"observation.features: this reader implements exactly {list(OBS_NAMES)} or "
                        f"{list(TRACKING_OBS_NAMES)}, got {obs['features']!r:.200}")
    if obs.get("dtype", "float32") != "float32":
        problems.append(f"observation.dtype: expected 'float32', got {obs['dtype']!r}")
    if act["mapping"] != "motor_thrusts":
        problems.append(f"action.mapping: expected 'motor_thrusts', got {act['mapping']!r}")
    if act["clip"] != [-1.0, 1.0]:
        problems.append(f"action.clip: expected [-1.0, 1.0], got {act['clip']!r:.80}")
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
