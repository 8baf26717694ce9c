"""``quadcosim animate``: frame count from fps and duration, the first frame shows the start, the scale
bar and grid are where the view puts them, bad options and a missing extra are exit-2 messages."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import yaml
from PIL import Image, ImageSequence

from quadcosim.cli import main

X0, Y0 = -0.6, 0.4
SIZE = 200
VIEW = (-1.0, 1.0, -1.0, 1.0)  # 100 px per metre


def scenario(name, kp_x=2.5):
    return {
        "name": name,
        "duration": 3.0,
        "controller": {"type": "pd", "gains": {"kp_x": kp_x}},
        "initial_state": {"x": X0, "y": Y0, "phi": 0.3},
        "setpoint": {"x": 0.0, "y": 0.0},
    }


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    d = tmp_path_factory.mktemp("flights")
    out = {}
    for name, kp in (("pd", 2.5), ("pd_soft", 1.0)):
        f = d / f"{name}.yaml"
        f.write_text(yaml.safe_dump(scenario(name, kp)))
        assert main(["run", str(f), "--out", str(d / name)]) == 0
        out[name] = d / name
    return out


def px(x, y):
    """World (m) -> pixel (column, row) for VIEW on a SIZE x SIZE frame (uniform scale)."""
    scale = SIZE / (VIEW[1] - VIEW[0])
    return int(round(SIZE / 2 + x * scale)), int(round(SIZE / 2 - y * scale))


def frames(path):
    with Image.open(path) as im:
        durations = []
        out = []
        for fr in ImageSequence.Iterator(im):
            durations.append(fr.info.get("duration"))
            out.append(np.asarray(fr.convert("RGB")))
        return out, durations


def dark_near(img, col, row, r=2):
    patch = img[row - r: row + r + 1, col - r: col + r + 1].astype(int)
    return bool((patch.sum(axis=2) < 3 * 90).any())


def test_gif_frame_count_follows_fps_and_duration_and_first_frame_shows_the_start(results, tmp_path):
    from cosim.result import Result

    gif = tmp_path / "flight.gif"
    assert main(["animate", str(results["pd"]), "--out", str(gif), "--fps", "10", "--duration", "2",
                 "--size", str(SIZE), "--view", *map(str, VIEW)]) == 0
    imgs, durations = frames(gif)
    assert len(imgs) == 20  # 2 s at 10 frames per second
    assert set(durations) == {100}
    first, last = imgs[0], imgs[-1]
    # the body (dark) is at the initial position in the first frame, not at the setpoint
    c0, r0 = px(X0, Y0)
    assert dark_near(first, c0, r0)
    assert not dark_near(first, *px(0.3, -0.3), r=4)
    # the setpoint cross (green) is drawn at (0, 0)
    cg, rg = px(0.0, 0.0)
    patch = first[rg - 4: rg + 5, cg - 4: cg + 5].astype(int)
    assert ((patch[..., 1] > 120) & (patch[..., 0] < 80) & (patch[..., 2] < 110)).any()
    # the last frame (t = 1.9 s) shows the body where the recorded flight is then, not at the start
    res = Result.load(results["pd"])
    k = int(np.argmin(np.abs(res.time - 1.9)))
    assert dark_near(last, *px(res["x"][k], res["y"][k]))
    assert not dark_near(last, c0, r0, r=1)
    # frames change over time (time stamp, motion, trail)
    assert not np.array_equal(imgs[0], imgs[1])


def test_overlay_and_speed_options(results, tmp_path):
    gif = tmp_path / "both.gif"
    assert main(["animate", str(results["pd"]), "--overlay", str(results["pd_soft"]), "--label", "PD",
                 "--label", "soft PD", "--out", str(gif), "--fps", "5", "--speed", "2",
                 "--size", str(SIZE), "--view", *map(str, VIEW)]) == 0
    imgs, _ = frames(gif)
    assert len(imgs) == 8  # 3 s of flight at 2x real time, 5 fps: 1.5 s of animation
    # the second flight is drawn tinted (purple) over the first
    later = imgs[3].astype(int)
    purple = (later[..., 0] > 100) & (later[..., 2] > 120) & (later[..., 1] < 100)
    assert purple.sum() > 10


def test_frames_are_drawn_by_the_rl_environments_drawing_code(results):
    from cosim.viz.animate import load_flight, render_frame
    from cosim.viz.drawing import draw_quadrotor

    f = load_flight(results["pd"])
    state, thrusts, goal = f.at(0.0)
    assert state[:2] == pytest.approx((X0, Y0))
    scale = 10.0 * max(thrusts)  # no arrow capped
    direct = draw_quadrotor(state, f.span, thrusts, scale, goal=goal, view=VIEW, size=(SIZE, SIZE),
                            arrow_length=2.0 * f.span, grid=True, scale_bar=True)
    ours = render_frame([f], 0.0, VIEW, (SIZE, SIZE), thrust_max=scale, trail=False, stamp=False)
    assert np.array_equal(ours, direct)
    # thrust arrows follow F1, F2 (here from u1, u2 with L): hover thrust split between the rotors
    assert sum(thrusts) == pytest.approx(f.F1[0] + f.F2[0])


def test_bad_options_are_errors(results, tmp_path, capsys):
    assert main(["animate", str(results["pd"]), "--out", str(tmp_path / "x.avi")]) == 2
    assert "--out" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:  # a bad number: argparse's one-line usage error, exit 2
        main(["animate", str(results["pd"]), "--out", str(tmp_path / "x.gif"), "--fps", "0"])
    assert e.value.code == 2
    assert "--fps" in capsys.readouterr().err
    assert main(["animate", str(tmp_path / "nowhere"), "--out", str(tmp_path / "y.gif")]) == 2
    assert "no such result folder" in capsys.readouterr().err
    assert not (tmp_path / "x.gif").exists() and not (tmp_path / "y.gif").exists()


def runs_of(mask_row):
    """Lengths of the runs of True in a 1-D boolean array."""
    out, n = [], 0
    for v in list(mask_row) + [False]:
        if v:
            n += 1
        elif n:
            out.append(n)
            n = 0
    return out


def test_frames_have_a_scale_bar_and_a_metre_grid(results, tmp_path):
    gif = tmp_path / "scale.gif"
    assert main(["animate", str(results["pd"]), "--out", str(gif), "--fps", "2", "--duration", "1",
                 "--size", str(SIZE), "--view", *map(str, VIEW)]) == 0
    first = frames(gif)[0][0].astype(int)
    # the view is 2 m wide: the bar is 0.5 m = 50 px long (100 px per metre), a dark bar near the bottom left
    bottom = first[SIZE - 30:, : SIZE // 2]
    dark = (np.abs(bottom - 60) <= 25).all(axis=2)
    longest = max(max(runs_of(row), default=0) for row in dark)
    assert 49 <= longest <= 51
    rows = [r for r in range(dark.shape[0]) if max(runs_of(dark[r]), default=0) >= 49]
    assert 3 <= len(rows) <= 8  # a bar a few pixels thick, not a line across the frame
    # grid lines every 0.5 m (whole metres darker) far from the flight: right half, lower part of the frame
    def gray(c, r):
        p = first[r, c]
        return int(p.max()) - int(p.min()) <= 6 and 170 <= p.mean() <= 240

    c_half, r_probe = px(0.5, 0)[0], px(0, -0.85)[1]
    assert gray(c_half, r_probe)
    assert gray(px(0.75, 0)[0], px(0, -0.5)[1])  # the y = -0.5 m line
    assert (first[r_probe, px(0.75, 0)[0]] >= 245).all()  # between grid lines: background
    assert gray(px(0, 0)[0], r_probe)
    assert first[r_probe, px(0, 0)[0]].mean() < first[r_probe, c_half].mean() - 15  # x = 0 m is darker


def test_bad_sizes_and_rates_are_exit_2_with_the_option_named(results, tmp_path, capsys):
    gif = tmp_path / "bad.gif"
    for args, name in ((["--size", "0"], "--size"), (["--size", "-5"], "--size"), (["--fps", "-1"], "--fps"),
                       (["--duration", "0"], "--duration"), (["--duration", "-2"], "--duration"),
                       (["--speed", "0"], "--speed")):
        with pytest.raises(SystemExit) as e:  # argparse's one-line usage error
            main(["animate", str(results["pd"]), "--out", str(gif), *args])
        assert e.value.code == 2, args
        err = capsys.readouterr().err
        assert name in err and args[1] in err, (args, err)
        assert "Traceback" not in err
    assert not gif.exists()


def run_cli(code):
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)


def test_size_zero_from_the_command_line_is_a_message_not_a_traceback(results, tmp_path):
    p = run_cli(f"import sys; from {main.__module__} import main; "
                f"sys.exit(main(['animate', {str(results['pd'])!r}, '--out', {str(tmp_path / 'a.gif')!r}, "
                f"'--size', '0']))")
    assert p.returncode == 2, p.stderr
    assert "--size" in p.stderr and "got '0'" in p.stderr and "Traceback" not in p.stderr


@pytest.mark.parametrize("missing", ["imageio", "PIL"])
def test_without_imageio_or_pillow_animate_names_the_extra(results, tmp_path, missing):
    # a module set to None in sys.modules cannot be imported: as if it were not installed
    p = run_cli(f"import sys; sys.modules[{missing!r}] = None; from {main.__module__} import main; "
                f"sys.exit(main(['animate', {str(results['pd'])!r}, '--out', {str(tmp_path / 'a.gif')!r}]))")
    assert p.returncode == 2, p.stderr
    assert 'pip install "quadcosim[studies]"' in p.stderr
    assert ("Pillow" if missing == "PIL" else "imageio") in p.stderr
    assert "Traceback" not in p.stderr
    assert not (tmp_path / "a.gif").exists()


def test_animate_help_names_its_extra(capsys):
    with pytest.raises(SystemExit) as e:
        main(["animate", "--help"])
    assert e.value.code == 0
    assert 'pip install "quadcosim[studies]"' in " ".join(capsys.readouterr().out.split())
