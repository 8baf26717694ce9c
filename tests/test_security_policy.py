"""Security: a policy file never runs code; a broken one is an exit-2 message naming the file.

The attack: a stable-baselines3 zip whose ``data`` entry holds a cloudpickle payload (here one
that creates a marker file when unpickled). Every command that takes a policy (``run`` with a
policy scenario, ``evaluate``, the policy block) must refuse it without opening it, and
``import-policy`` (the one place that loads such zips) must refuse without ``--trust``.
"""

from __future__ import annotations

import base64
import hashlib
import json
import pickle
import zipfile
from pathlib import Path

import numpy as np
import pytest

from controllers.policy import (
    PolicyBlock,
    PolicyFormatError,
    load_policy,
    save_policy,
)
from controllers.policy_format import OBS_DIM
from quadcosim.cli import main
from rl.config import EnvConfig
from rl.interface import action_spec, observation_spec


class _Payload:
    """Unpickling this calls open(marker, "w"): the file appears iff the payload ran."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def crafted_zip(folder: Path, marker: Path) -> Path:
    """A policy.zip laid out like stable-baselines3's, its ``data`` entry carrying the payload."""
    payload = base64.b64encode(pickle.dumps(_Payload(marker))).decode()
    data = {"policy_class": {":type:": "<class 'abc.ABCMeta'>", ":serialized:": payload},
            "observation_space": {":type:": "<class 'gymnasium.spaces.box.Box'>", ":serialized:": payload}}
    z = folder / "policy.zip"
    with zipfile.ZipFile(z, "w") as f:
        f.writestr("data", json.dumps(data))
        f.writestr("_stable_baselines3_version", "2.9.2")
        f.writestr("policy.pth", b"")
    # the training config the old loader read beside the zip
    (folder / "config.json").write_text(json.dumps({"env": EnvConfig().as_dict(), "command": "x", "seed": 0}))
    return z


@pytest.fixture
def attack(tmp_path):
    marker = tmp_path / "PWNED"
    z = crafted_zip(tmp_path, marker)
    # the payload is live: unpickling it does create the marker
    pickle.loads(base64.b64decode(json.loads(zipfile.ZipFile(z).read("data"))["policy_class"][":serialized:"]))
    assert marker.exists()
    marker.unlink()
    return z, marker


def random_policy(folder: Path, seed=0, sizes=(OBS_DIM, 16, 16, 2)) -> Path:
    rng = np.random.default_rng(seed)
    ws = [rng.normal(0, 0.3, (b, a)) for a, b in zip(sizes[:-1], sizes[1:])]
    bs = [rng.normal(0, 0.1, b) for b in sizes[1:]]
    cfg = EnvConfig()
    return save_policy(folder, ws, bs, "tanh", observation_spec(cfg), action_spec(cfg), cfg.as_dict(),
                       {"made_by": "test"})


def scenario_with(tmp_path, policy) -> Path:
    p = tmp_path / "policy_run.yaml"
    p.write_text(f"name: policy_run\nduration: 0.1\ncontroller: {{type: policy, policy: {policy}}}\n"
                 f"setpoint: {{x: 0.5, y: 0.5}}\n")
    return p


# ------------------------------------------------------------ the attack
def test_run_with_a_crafted_zip_never_unpickles(attack, tmp_path, capsys):
    z, marker = attack
    rc = main(["run", str(scenario_with(tmp_path, z)), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert rc == 2 and not marker.exists()
    assert "zip" in err and "import-policy" in err and "Traceback" not in err
    assert not (tmp_path / "out" / "result.csv").exists()


def test_check_refuses_a_crafted_zip_without_opening_it(attack, tmp_path, capsys):
    z, marker = attack
    rc = main(["check", str(scenario_with(tmp_path, z))])
    err = capsys.readouterr().err
    assert rc in (1, 2) and not marker.exists()  # check: INVALID (its exit code for invalid files)
    assert "controller.policy" in err and "zip archive" in err


def test_evaluate_with_a_crafted_zip_never_unpickles(attack, tmp_path, capsys):
    z, marker = attack
    rc = main(["evaluate", "--policy", str(z), "--episodes", "1", "--out", str(tmp_path / "ev"), "--no-plots"])
    err = capsys.readouterr().err
    assert rc == 2 and not marker.exists()
    assert str(z) in err and "never opened" in err


def test_policy_block_refuses_a_crafted_zip(attack):
    z, marker = attack
    with pytest.raises(PolicyFormatError, match="zip archive"):
        PolicyBlock(z)
    with pytest.raises(PolicyFormatError, match="zip archive"):
        PolicyBlock(z.rename(z.with_suffix(".json")))  # a zip is recognised by its bytes, not its name
    assert not marker.exists()


def test_import_policy_without_trust_refuses(attack, tmp_path, capsys):
    z, marker = attack
    rc = main(["import-policy", str(z), "--out", str(tmp_path / "conv")])
    err = capsys.readouterr().err
    assert rc == 2 and not marker.exists() and not (tmp_path / "conv").exists()
    assert "--trust" in err and "code" in err


def test_import_policy_help_says_it_runs_code(capsys):
    with pytest.raises(SystemExit):
        main(["import-policy", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert "runs code chosen by whoever wrote the file" in out and "--trust" in out


def test_pickled_arrays_in_the_weights_are_refused(tmp_path):
    """An .npz whose array is a pickled object (with a payload) is refused by allow_pickle=False."""
    marker = tmp_path / "PWNED"
    pol = random_policy(tmp_path / "p")
    good = dict(np.load(pol / "weights.npz"))
    evil = np.empty(1, dtype=object)
    evil[0] = _Payload(marker)
    good["W0"] = evil
    np.savez(pol / "weights.npz", **good)
    meta = json.loads((pol / "policy.json").read_text())
    meta["weights"]["sha256"] = hashlib.sha256((pol / "weights.npz").read_bytes()).hexdigest()
    (pol / "policy.json").write_text(json.dumps(meta))
    with pytest.raises(PolicyFormatError, match="weights.npz"):
        load_policy(pol)
    assert not marker.exists()


# ------------------------------------------------------------ broken files
def _edit_json(pol: Path, fn):
    meta = json.loads((pol / "policy.json").read_text())
    fn(meta)
    (pol / "policy.json").write_text(json.dumps(meta))


def _rewrite_weights(pol: Path, fn):
    arrays = dict(np.load(pol / "weights.npz"))
    fn(arrays)
    np.savez(pol / "weights.npz", **arrays)
    _edit_json(pol, lambda m: m["weights"].__setitem__(
        "sha256", hashlib.sha256((pol / "weights.npz").read_bytes()).hexdigest()))


BROKEN = {
    "not UTF-8": (lambda p: (p / "policy.json").write_bytes(b'{"format": "quadcosim-policy\xe9"}'),
                  "policy.json", "not UTF-8"),
    "a list": (lambda p: (p / "policy.json").write_text("[1, 2]"), "policy.json", "expected a JSON object"),
    "invalid JSON": (lambda p: (p / "policy.json").write_text('{"format": '), "policy.json", "invalid JSON"),
    "NaN in the JSON": (lambda p: (p / "policy.json").write_text(
        (p / "policy.json").read_text().replace('"sample_period": 0.02', '"sample_period": NaN')),
        "policy.json", "NaN is not valid JSON"),
    "deep nesting": (lambda p: (p / "policy.json").write_text("[" * 100000 + "]" * 100000),
                     "policy.json", "invalid JSON"),
    "unknown key": (lambda p: _edit_json(p, lambda m: m.__setitem__("pickle", "yes")), "policy.json",
                    "pickle: unknown key"),
    "unknown nested key": (lambda p: _edit_json(p, lambda m: m["network"].__setitem__("code", "x")),
                           "policy.json", "network.code: unknown key"),
    "wrong type": (lambda p: _edit_json(p, lambda m: m["action"].__setitem__("motor_max", "big")),
                   "policy.json", "action.motor_max: expected a number"),
    "missing key": (lambda p: _edit_json(p, lambda m: m.pop("network")), "policy.json", "network: required key missing"),
    "other features": (lambda p: _edit_json(p, lambda m: m["observation"].__setitem__("features", ["ex"])),
                       "policy.json", "observation.features"),
    "wrong layer sizes": (lambda p: _edit_json(p, lambda m: m["network"].__setitem__("layer_sizes",
                                                                                    [OBS_DIM, 8, 2])),
                          "weights.npz", "expected the members"),
    "huge layers": (lambda p: _edit_json(p, lambda m: m["network"].__setitem__("layer_sizes",
                                                                              [OBS_DIM, 4096, 4096, 4096, 2])),
                    "policy.json", "parameters, more than the limit"),
    "unknown activation": (lambda p: _edit_json(p, lambda m: m["network"].__setitem__("activation", "eval")),
                           "policy.json", "network.activation"),
    "env that disagrees": (lambda p: _edit_json(p, lambda m: m["env"].__setitem__("int_limit", 0.5)),
                           "policy.json", "observation: differs"),
    "unknown env key": (lambda p: _edit_json(p, lambda m: m["env"].__setitem__("warp", 1.0)),
                        "policy.json", "env"),
    "NaN weights": (lambda p: _rewrite_weights(p, lambda a: a["W1"].__setitem__((0, 0), np.nan)),
                    "weights.npz", "non-finite"),
    "wrong shapes": (lambda p: _rewrite_weights(p, lambda a: a.__setitem__("W1", a["W1"][:, :3])),
                     "weights.npz", "shape"),
    "integer weights": (lambda p: _rewrite_weights(p, lambda a: a.__setitem__("b0", a["b0"].astype(np.int64))),
                        "weights.npz", "dtype"),
    "extra member": (lambda p: _rewrite_weights(p, lambda a: a.__setitem__("extra", np.zeros(1))),
                     "weights.npz", "members"),
    "tampered weights": (lambda p: _flip_byte(p / "weights.npz"), "weights.npz", "SHA-256"),
    "missing weights": (lambda p: (p / "weights.npz").unlink(), "weights.npz", "missing"),
    "weights not an npz": (lambda p: _rewrite_bytes(p, b"not a zip at all"), "weights.npz", "not an .npz"),
}


def _flip_byte(f: Path):
    raw = bytearray(f.read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    f.write_bytes(bytes(raw))


def _rewrite_bytes(pol: Path, raw: bytes):
    (pol / "weights.npz").write_bytes(raw)
    _edit_json(pol, lambda m: m["weights"].__setitem__("sha256", hashlib.sha256(raw).hexdigest()))


@pytest.mark.parametrize("case", sorted(BROKEN))
def test_broken_policy_files_give_exit_2_naming_the_file(case, tmp_path, capsys):
    breaker, fname, words = BROKEN[case]
    pol = random_policy(tmp_path / "pol")
    breaker(pol)
    rc = main(["evaluate", "--policy", str(pol), "--episodes", "1", "--out", str(tmp_path / "ev"), "--no-plots"])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert str(pol / fname) in err and words in err, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_broken_policy_in_a_scenario_gives_exit_2(tmp_path, capsys):
    pol = random_policy(tmp_path / "pol")
    _rewrite_weights(pol, lambda a: a["b2"].__setitem__(0, np.inf))
    rc = main(["run", str(scenario_with(tmp_path, pol)), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert rc == 2 and "controller.policy" in err and "non-finite" in err and "weights.npz" in err


@pytest.mark.parametrize("path, words", [("/nope", "'/nope' does not exist"),
                                         ("/nope.zip", "'/nope.zip' does not exist")])
def test_evaluate_missing_policy_says_it_does_not_exist(path, words, capsys):
    rc = main(["evaluate", "--policy", path, "--episodes", "1"])
    err = capsys.readouterr().err
    assert rc == 2 and words in err and "config.json" not in err


def test_a_folder_without_policy_json_is_refused(tmp_path):
    with pytest.raises(PolicyFormatError, match="without policy.json"):
        load_policy(tmp_path)


# ------------------------------------------------------------ the format itself
def test_saved_policy_round_trips_and_runs_numpy_only(tmp_path):
    """The block's action is clip(W2 tanh(W1 tanh(W0 o + b0) + b1) + b2) written out by hand."""
    pol = load_policy(random_policy(tmp_path / "pol", seed=3))
    raw = np.load(tmp_path / "pol" / "weights.npz", allow_pickle=False)
    w = [raw[f"W{i}"].astype(np.float64) for i in range(3)]
    b = [raw[f"b{i}"].astype(np.float64) for i in range(3)]
    rng = np.random.default_rng(1)
    obs = rng.uniform(-2, 2, (500, OBS_DIM)).astype(np.float32)
    for o in obs[:50]:
        h = np.tanh(w[0] @ o.astype(np.float64) + b[0])
        h = np.tanh(w[1] @ h + b[1])
        ref = np.clip(w[2] @ h + b[2], -1, 1)
        np.testing.assert_allclose(pol.act(o), ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(pol.act(obs)[:50], [pol.act(o) for o in obs[:50]], rtol=0, atol=1e-12)
    block = PolicyBlock(pol)
    block.reset()
    u = block.step(0.0, [0.5, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    a = block.last_action
    mm, L = pol.action.motor_max, pol.action.arm_length
    f1, f2 = 0.5 * mm * (a[0] + 1), 0.5 * mm * (a[1] + 1)
    assert u == pytest.approx((f1 + f2, 0.5 * L * (f1 - f2)), rel=1e-12)
    assert block.sample_period == pol.sample_period == EnvConfig().dt


def test_the_committed_policies_load(tmp_path):
    root = Path(__file__).resolve().parents[1] / "results" / "ppo"
    for folder in (root / "policy", root / "robust" / "policy"):
        pol = load_policy(folder)
        assert pol.mlp.layer_sizes == [OBS_DIM, 64, 64, 2] and pol.mlp.activation == "tanh"
    assert not list(root.rglob("*.zip")), "stable-baselines3 zips are not committed (regenerable by training)"


def test_evaluate_out_that_is_a_file_is_a_message(tmp_path, capsys):
    pol = random_policy(tmp_path / "pol")
    (tmp_path / "file").write_text("x")
    rc = main(["evaluate", "--policy", str(pol), "--episodes", "1", "--out", str(tmp_path / "file")])
    assert rc == 2 and "is not a folder" in capsys.readouterr().err
    assert (tmp_path / "file").read_text() == "x"
