"""fila plot animation: an MP4 (H.264) through ffmpeg when ffmpeg is installed; without it a GIF, and it says
so. The MP4 test is skipped, with the reason, where there is no ffmpeg (Debian: apt-get install ffmpeg)."""
import json
import os
import shutil
import subprocess
import sys

import pytest

from conftest import run_fila

FFMPEG = shutil.which("ffmpeg")
FFPROBE = shutil.which("ffprobe")


@pytest.fixture(scope="module")
def ivp(tmp_path_factory):
    """A short IVP just above the first instability: enough frames for the last-quarter animation."""
    out = tmp_path_factory.mktemp("animation") / "w.h5"
    run_fila("ivp", "-fil_N", 10, "-fil_f", 40, "-ivp_t_final", 0.5, "-ivp_dt", 0.005, "-ivp_output_dt", 0.01,
             "-o", out, "-quiet", check=0)
    return out


def animate(ivp, out, **env):
    cmd = [sys.executable, "-m", "fila_petsc", "plot", "animation", str(ivp), "-o", str(out)]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=600, env=dict(os.environ, **env))


@pytest.mark.skipif(FFMPEG is None, reason="no ffmpeg on this machine (apt-get install ffmpeg): MP4 not tested")
def test_mp4_through_ffmpeg(ivp, tmp_path):
    out = tmp_path / "w.mp4"
    res = animate(ivp, out)
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["figure"] == str(out) and "GIF" not in res.stderr
    head = out.read_bytes()[:12]
    assert head[4:8] == b"ftyp", head                  # an ISO base media (MP4) file
    if FFPROBE:
        probe = subprocess.run([FFPROBE, "-v", "error", "-select_streams", "v:0", "-count_frames", "-show_entries",
                                "stream=codec_name,width,height,pix_fmt,nb_read_frames", "-of", "json", str(out)],
                               capture_output=True, text=True, check=True)
        stream = json.loads(probe.stdout)["streams"][0]
        assert stream["codec_name"] == "h264" and stream["pix_fmt"] == "yuv420p", stream   # plays everywhere
        assert (stream["width"], stream["height"]) == (800, 440), stream
        assert int(stream["nb_read_frames"]) > 10, stream


def test_gif_without_ffmpeg(ivp, tmp_path):
    """matplotlib looks for ffmpeg at rcParams['animation.ffmpeg_path']: pointed nowhere, the GIF is written
    next to the asked MP4's name, the output says so, and the status is 0."""
    rc = tmp_path / "matplotlibrc"
    rc.write_text("animation.ffmpeg_path: %s\n" % (tmp_path / "no-ffmpeg"))
    out = tmp_path / "w.mp4"
    res = animate(ivp, out, MATPLOTLIBRC=str(rc))
    assert res.returncode == 0, res.stderr
    gif = json.loads(res.stdout)["figure"]
    assert gif == str(tmp_path / "w.gif") and not out.exists()
    assert open(gif, "rb").read(6) in (b"GIF87a", b"GIF89a")
    assert "no ffmpeg" in res.stderr and "GIF" in res.stderr and str(gif) in res.stderr, res.stderr
