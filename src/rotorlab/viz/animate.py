"""``rotorlab animate``: a video of what flew, from a run's folder (``log.nc``: one vehicle, a
batch's first run, or a world's vehicles) or a comparison's (``runs/<case>--<variant>/``: the
variants of one case overlaid, each vehicle's trail in its variant's colour). Frames from
:mod:`rotorlab.viz.frames` (arms in rotor colours, body z axis, trails, references, time);
MP4 through imageio-ffmpeg (it ships its own ffmpeg: ``pip install 'rotorlab[video]'``), GIF
through Pillow (matplotlib's own dependency). Headless, with a progress bar."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rotorlab.viz.frames import Body, FrameDrawer, rotation

FloatArray = NDArray[np.float64]
SEPARATOR = "--"
MAX_FRAMES = 20_000
"""The most frames one video gets (refused above, with the option that shortens it)."""


class AnimateError(ValueError):
    """A folder or option cannot be animated (the message names it)."""


@dataclass
class Track:
    """One vehicle's flight: time [s], positions (T, 3), Euler angles (T, 3), reference
    (T, 3), rotor positions (N, 3) in the body frame, label and colour."""

    t: FloatArray
    p: FloatArray
    rpy: FloatArray
    ref: FloatArray
    rotors: FloatArray
    label: str
    colour: str
    wind: FloatArray | None = None


def _open(path: Path) -> Any:
    import xarray as xr

    with xr.open_dataset(path, engine="h5netcdf") as ds:
        return ds.load()


def _rotors(ds: Any, j: int | None) -> FloatArray:
    if j is not None and "rotor_x_m" in ds:
        x, y = ds["rotor_x_m"].values[j], ds["rotor_y_m"].values[j]
    else:
        v = json.loads(ds.attrs["scenario_json"])["vehicle"]
        if "rotor_x_m" not in v:  # a preset with overrides, not yet resolved
            from rotorlab.experiments.scenario import VehicleSpec

            res = VehicleSpec.model_validate(v).resolve()
            v = {"rotor_x_m": res.rotor_x_m, "rotor_y_m": res.rotor_y_m}
        x, y = np.asarray(v["rotor_x_m"]), np.asarray(v["rotor_y_m"])
    return np.column_stack([x, y, np.zeros(len(x))])


def tracks_of(ds: Any, label: str = "", colour: str | None = None) -> list[Track]:
    """The vehicles of one ``log.nc`` (a world's vehicles, or the first logged run)."""
    t = ds["time"].values
    out = []
    if "vehicle" in ds.dims:
        names = [str(n) for n in ds["vehicle"].values]
        for j, name in enumerate(names):
            out.append(
                Track(
                    t,
                    ds["p_W"].values[j, 0],
                    ds["rpy"].values[j, 0],
                    ds["p_ref_W"].values[j],
                    _rotors(ds, j),
                    f"{label} {name}".strip(),
                    colour or f"C{j % 10}",
                    ds["wind_W"].values[j, 0] if "wind_W" in ds else None,
                )
            )
        return out
    out.append(
        Track(
            t,
            ds["p_W"].values[0],
            ds["rpy"].values[0],
            ds["p_ref_W"].values,
            _rotors(ds, None),
            label,
            colour or "0.4",
            ds["wind_W"].values[0] if "wind_W" in ds else None,
        )
    )
    return out


def find_tracks(folder: Path, case: str | None, variant: str | None) -> tuple[list[Track], str]:
    """The tracks to draw from ``folder`` and a title."""
    folder = Path(folder)
    if (folder / "log.nc").exists():
        if case is not None or variant is not None:
            raise AnimateError(f"--case/--variant: {folder} is a single run, not a comparison")
        return tracks_of(_open(folder / "log.nc")), folder.name
    runs = folder / "runs"
    if not runs.is_dir():
        raise AnimateError(f"{folder}: no log.nc and no runs/ (a run's or a comparison's folder)")
    keys = sorted(p.name for p in runs.iterdir() if (p / "log.nc").exists())
    if not keys:
        raise AnimateError(f"{runs}: no runs with a log.nc")
    pairs = [
        (k.split(SEPARATOR)[0], k.split(SEPARATOR)[-1]) if SEPARATOR in k else (k, k) for k in keys
    ]
    has_cases = any(SEPARATOR in k for k in keys)
    if has_cases:
        cases = sorted({c for c, _ in pairs})
        if case is None:
            case = cases[0]
        if case not in cases:
            raise AnimateError(f"--case: {case!r} is not one of {', '.join(cases)}")
        chosen = [(k, v) for k, (c, v) in zip(keys, pairs, strict=True) if c == case]
    else:
        if case is not None:
            raise AnimateError("--case: this comparison has no cases (only variants)")
        chosen = [(k, k) for k in keys]
    if variant is not None:
        chosen = [(k, v) for k, v in chosen if v == variant]
        if not chosen:
            raise AnimateError(f"--variant: {variant!r} is not a variant of this comparison")
    tracks: list[Track] = []
    for i, (key, name) in enumerate(chosen):
        colour = f"C{i % 10}" if len(chosen) > 1 else None
        tracks += tracks_of(_open(runs / key / "log.nc"), name, colour)
    title = f"{folder.name}: {case}" if has_cases else folder.name
    return tracks, title


def animate(
    folder: str | Path,
    out: str | Path,
    *,
    speed: float = 1.0,
    fps: float = 25.0,
    case: str | None = None,
    variant: str | None = None,
    size_px: tuple[int, int] = (640, 560),
    progress: bool = True,
) -> Path:
    """Write the video of ``folder`` into ``out`` (``.mp4`` or ``.gif``); ``speed`` = video
    time per flight time (2: twice as fast). Returns the path."""
    out = Path(out)
    if out.suffix.lower() not in (".mp4", ".gif"):
        raise AnimateError(f"--out: {out.name}: give a .mp4 or a .gif file")
    if not (np.isfinite(speed) and 1e-3 <= speed <= 1e3):
        raise AnimateError(f"--speed: must be in [0.001, 1000], got {speed}")
    if not (np.isfinite(fps) and 1.0 <= fps <= 120.0):
        raise AnimateError(f"--fps: must be in [1, 120], got {fps}")
    tracks, title = find_tracks(Path(folder), case, variant)
    t_end = max(float(tr.t[np.isfinite(tr.p[:, 0])][-1]) for tr in tracks)
    frames = int(t_end / speed * fps) + 1
    if frames > MAX_FRAMES:
        raise AnimateError(
            f"--speed: {frames} frames at {fps:g} fps (more than {MAX_FRAMES}); raise --speed"
        )
    pts = np.concatenate([np.concatenate([tr.p, tr.ref]) for tr in tracks])
    pts = pts[np.isfinite(pts).all(axis=1)]
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre, half = (lo + hi) / 2, max(float((hi - lo).max()) / 2 + 0.3, 0.5)
    bounds = (centre - half, centre + half)
    arm = max(float(np.abs(tr.rotors).max()) for tr in tracks)
    arm_scale = max(1.0, 0.04 * 2 * half / max(arm, 1e-6))
    drawer = FrameDrawer(size_px)
    writer = _writer(out, size_px, fps)
    bar = None
    if progress:
        from rotorlab.progress import Progress

        bar = Progress(frames, unit="frame", desc=f"animate {out.name}")
    done = False
    try:
        for i in range(frames):
            tf = i * speed / fps
            bodies = []
            for tr in tracks:
                k = min(int(np.searchsorted(tr.t, tf, side="right")) - 1, len(tr.t) - 1)
                ok = np.isfinite(tr.p[: k + 1, 0])
                if not ok.any():
                    continue
                last = int(np.flatnonzero(ok)[-1])  # a vehicle that stopped stays where it did
                bodies.append(
                    Body(
                        p=tr.p[last],
                        R=rotation(tr.rpy[last]),
                        rotors=tr.rotors,
                        trail=tr.p[: last + 1][ok[: last + 1]],
                        reference=tr.ref[min(k, len(tr.ref) - 1)],
                        label=tr.label,
                        colour=tr.colour,
                        wind=tr.wind[last] if tr.wind is not None else None,
                    )
                )
            frame = drawer.draw(
                bodies,
                bounds=bounds,
                title=f"{title}   t = {tf:6.2f} s  (×{speed:g})",
                arm_scale=arm_scale,
                legend=len(tracks) > 1,
            )
            writer.send(frame)
            if bar is not None:
                bar.update(1)
        done = True
    finally:
        writer.close(keep=done)  # an interrupted video is not left half-made
        drawer.close()
        if bar is not None:
            bar.close()
    return out


class _Gif:
    def __init__(self, out: Path, fps: float) -> None:
        self.out, self.fps = out, fps
        self.frames: list[Any] = []

    def send(self, frame: NDArray[np.uint8]) -> None:
        from PIL import Image

        self.frames.append(Image.fromarray(frame).quantize(colors=128))

    def close(self, keep: bool = True) -> None:
        if keep and self.frames:
            tmp = self.out.with_name(self.out.name + ".part")
            self.frames[0].save(
                tmp,
                format="GIF",
                save_all=True,
                append_images=self.frames[1:],
                duration=round(1000 / self.fps),
                loop=0,
            )
            tmp.replace(self.out)


class _Mp4:
    """H.264 MP4 through the ffmpeg binary imageio-ffmpeg ships (its own pipes, closed here:
    imageio-ffmpeg's frame writer leaves its pipes to the garbage collector)."""

    def __init__(self, out: Path, size_px: tuple[int, int], fps: float) -> None:
        try:
            import imageio_ffmpeg
        except ImportError:
            raise AnimateError(
                "--out: MP4 needs imageio-ffmpeg (pip install 'rotorlab[video]'); or write a .gif"
            ) from None
        import subprocess
        import tempfile

        self.out = out
        self.tmp = out.with_name(out.stem + ".part.mp4")
        self.log = tempfile.TemporaryFile()
        w, h = size_px
        cmd = [
            imageio_ffmpeg.get_ffmpeg_exe(), "-y", "-loglevel", "error",
            "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", f"{w}x{h}", "-r", f"{fps:g}", "-i", "-",
            "-an", "-c:v", "libx264", "-pix_fmt", "yuv420p", "-crf", "23", "-f", "mp4",
            str(self.tmp),
        ]  # fmt: skip
        self.proc = subprocess.Popen(
            cmd, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=self.log
        )

    def send(self, frame: NDArray[np.uint8]) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.write(np.ascontiguousarray(frame).tobytes())

    def close(self, keep: bool = True) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.close()
        rc = self.proc.wait()
        self.log.seek(0)
        said = self.log.read().decode(errors="replace").strip().splitlines()
        self.log.close()
        if rc != 0 or not keep:
            self.tmp.unlink(missing_ok=True)
            if rc != 0 and keep:
                raise AnimateError(f"--out: ffmpeg failed ({said[-1] if said else rc})")
            return
        self.tmp.replace(self.out)


def _writer(out: Path, size_px: tuple[int, int], fps: float) -> Any:
    out.parent.mkdir(parents=True, exist_ok=True)
    return _Gif(out, fps) if out.suffix.lower() == ".gif" else _Mp4(out, size_px, fps)
