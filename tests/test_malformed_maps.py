"""Malformed maps: ``load_map`` and every command that takes ``--map``/``--maps`` refuse each one
in one clear line, before any work.

Each case below builds one malformed map (a bad field, a bad number, a broken or oversized image,
an odd encoding, deep nesting, the wrong kind of file) and says which file and which words the
message must name. ``load_map`` must raise ValueError or FileNotFoundError with a one-line message
(never another exception), and ``show-map``, ``explore`` and ``evaluate`` must exit 2 with one
``error:`` line on stderr, print nothing else and write no output folder.
"""

from __future__ import annotations

import io
import random
import re
import struct
import warnings
import zlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import yaml
from PIL import Image

from cso_tutorial.cli import main
from cso_tutorial.world import load_map, mapio

BASE = {
    "image": "m.pgm",
    "resolution": 0.05,
    "origin": [0.0, 0.0, 0.0],
    "negate": 0,
    "occupied_thresh": 0.65,
    "free_thresh": 0.196,
}
NAN, INF = float("nan"), float("inf")


def room_grey(h: int = 12, w: int = 16) -> np.ndarray:
    """Image grey levels: a free room inside a one-pixel occupied frame."""
    grey = np.zeros((h, w), np.uint8)
    grey[1:-1, 1:-1] = 254
    return grey


def pgm_bytes(grey: np.ndarray) -> bytes:
    h, w = grey.shape
    return f"P5\n{w} {h}\n255\n".encode() + grey.astype(np.uint8).tobytes()


def png_bytes(grey: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    Image.fromarray(grey).save(buffer, format="PNG")
    return buffer.getvalue()


def float_tiff_bytes() -> bytes:
    """A 4 x 4 TIFF of 32-bit float samples (a pixel format maps do not use)."""
    buffer = io.BytesIO()
    Image.fromarray(np.zeros((4, 4), np.float32), mode="F").save(buffer, format="TIFF")
    return buffer.getvalue()


def png_header(width: int, height: int) -> bytes:
    """A PNG signature and IHDR chunk claiming ``width x height`` 8-bit grey pixels."""
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    chunk = b"IHDR" + ihdr
    return (
        b"\x89PNG\r\n\x1a\n" + struct.pack(">I", 13) + chunk + struct.pack(">I", zlib.crc32(chunk))
    )


# --------------------------------------------------------------------------------- the cases
@dataclass(frozen=True)
class Case:
    """One malformed map: ``build(folder)`` writes it and returns the path to load.

    Attributes:
        name: The test id.
        build: Writes the files into a folder; returns the path given to ``load_map``/``--map``.
        match: A regex the message must hold (the field, the allowed values, the problem).
        names: The file name the message must hold (default: the built path's name).
        resolution: The resolution passed with it (``load_map(resolution=)``, ``--resolution``).
    """

    name: str
    build: Callable[[Path], Path]
    match: str
    names: str | None = None
    resolution: float | None = None


def fields(**changes) -> Callable[[Path], Path]:
    """``m.pgm`` (the room) and ``m.yaml`` with BASE changed (a value of None drops the key)."""

    def build(folder: Path) -> Path:
        (folder / "m.pgm").write_bytes(pgm_bytes(room_grey()))
        meta = {k: v for k, v in {**BASE, **changes}.items() if v is not None}
        path = folder / "m.yaml"
        path.write_text(yaml.safe_dump(meta))
        return path

    return build


def yaml_bytes(data: bytes, name: str = "m.yaml") -> Callable[[Path], Path]:
    """``m.pgm`` (the room) and a YAML file of exactly ``data``."""

    def build(folder: Path) -> Path:
        (folder / "m.pgm").write_bytes(pgm_bytes(room_grey()))
        path = folder / name
        path.write_bytes(data)
        return path

    return build


def yaml_text(text: str) -> Callable[[Path], Path]:
    return yaml_bytes(text.encode())


def image(data: bytes, name: str = "m.pgm") -> Callable[[Path], Path]:
    """An image file of exactly ``data`` and a valid ``m.yaml`` naming it."""

    def build(folder: Path) -> Path:
        (folder / name).write_bytes(data)
        path = folder / "m.yaml"
        path.write_text(yaml.safe_dump({**BASE, "image": name}))
        return path

    return build


def bare(data: bytes, name: str = "m.pgm") -> Callable[[Path], Path]:
    """A bare image file of exactly ``data`` (loaded with a resolution)."""

    def build(folder: Path) -> Path:
        path = folder / name
        path.write_bytes(data)
        return path

    return build


def image_folder(folder: Path) -> Path:
    (folder / "sub").mkdir()
    path = folder / "m.yaml"
    path.write_text(yaml.safe_dump({**BASE, "image": "sub"}))
    return path


def yaml_folder(folder: Path) -> Path:
    path = folder / "d.yaml"
    path.mkdir()
    return path


def laughs(levels: int = 9) -> str:
    """A YAML 'billion laughs': each anchor a list of nine of the one before (9**levels items
    in all, kept as shared references), given as the origin."""
    lines = ["l0: &l0 [1, 1, 1, 1, 1, 1, 1, 1, 1]"]
    for k in range(1, levels):
        lines.append(f"l{k}: &l{k} [{', '.join([f'*l{k - 1}'] * 9)}]")
    body = {k: v for k, v in BASE.items() if k != "origin"}
    return yaml.safe_dump(body) + "\n".join(lines) + f"\norigin: *l{levels - 1}\n"


def deep(opening: str, closing: str, depth: int = 3000) -> str:
    return yaml.safe_dump(BASE) + "extra: " + opening * depth + "1" + closing * depth + "\n"


GOOD = yaml.safe_dump(BASE)
TRUNCATED_PNG = png_bytes(room_grey())[:60]
BROKEN_PNG = bytearray(png_bytes(room_grey()))
BROKEN_PNG[45:55] = b"\x00" * 10  # inside the IDAT chunk: its CRC no longer matches

CASES = [
    # Missing keys.
    Case("no image", fields(image=None), "missing required field 'image'"),
    Case("no resolution", fields(resolution=None), "missing required field 'resolution'"),
    Case("no origin", fields(origin=None), "missing required field 'origin'"),
    Case("no occupied_thresh", fields(occupied_thresh=None), "missing required field 'occupied_"),
    # Bad numbers.
    Case("resolution NaN", fields(resolution=NAN), "'resolution' must be a finite number > 0"),
    Case("resolution inf", fields(resolution=INF), "'resolution' must be a finite number > 0"),
    Case("resolution -inf", fields(resolution=-INF), "'resolution' must be a finite number"),
    Case("resolution < 0", fields(resolution=-0.05), r"'resolution' must be in \[0.001, 100\]"),
    Case("resolution 0", fields(resolution=0), "'resolution' must be > 0 metres per cell"),
    Case("resolution 1e300", fields(resolution=1e300), r"'resolution' must be in \[0.001, 100\]"),
    Case("resolution 1e-300", fields(resolution=1e-300), r"'resolution' must be in \[0.001, "),
    Case("resolution string", fields(resolution="fine"), "'resolution' must be a finite number"),
    Case("resolution list", fields(resolution=[0.05]), "'resolution' must be a finite number"),
    Case("resolution bool", fields(resolution=True), "'resolution' must be .*boolean"),
    Case(
        "resolution 400 digits",
        yaml_text(GOOD.replace("resolution: 0.05", "resolution: 1" + "0" * 400)),
        "'resolution' must be a finite number",
    ),
    Case("origin NaN", fields(origin=[NAN, 0, 0]), r"'origin' must be \[x, y, yaw\] of finite"),
    Case("origin yaw inf", fields(origin=[0, 0, INF]), r"'origin' must be \[x, y, yaw\] of fin"),
    Case("origin 1e300", fields(origin=[1e300, 0, 0]), r"'origin' x must be in \[-1e\+06, 1e\+"),
    Case("origin y -1e7", fields(origin=[0, -1e7, 0]), r"'origin' y must be in \[-1e\+06, "),
    Case("origin string", fields(origin="0 0 0"), r"'origin' must be \[x, y, yaw\]"),
    Case("origin nested", fields(origin=[[0, 0], 0, 0]), r"'origin' must be \[x, y, yaw\]"),
    Case("origin 4 numbers", fields(origin=[0, 0, 0, 0]), r"'origin' must be \[x, y, yaw\]"),
    Case(
        "far corner",
        fields(resolution=100, origin=[999_000.0, 0, 0]),
        r"the map reaches \(1\.0006e\+06, 1200\) m .* must lie in \[-1e\+06, 1e\+06\] metres",
    ),
    Case("occupied_thresh 2", fields(occupied_thresh=2), r"'occupied_thresh' must be in \[0.0,"),
    Case("free >= occupied", fields(free_thresh=0.9), "must be below 'occupied_thresh'"),
    Case("negate 2", fields(negate=2), "'negate' must be 0 or 1"),
    Case("mode unknown", fields(mode="fancy"), "'mode' must be one of"),
    Case("start 1e300", fields(start=[1e300, 0.3, 0]), r"'start' x must be in \[-1e\+06"),
    Case("start string", fields(start="1 1 0"), r"'start' must be \[x, y, theta\]"),
    Case("start off the map", fields(start=[50.0, 0.3, 0]), "'start' .* is outside the map"),
    Case("circle radius < 0", fields(circles=[[0.2, 0.2, -1]]), "needs a radius > 0"),
    Case("circle far", fields(circles=[[1e300, 0.2, 0.1]]), "'circles' entry 0 must have x, y"),
    Case("circle of 2", fields(circles=[[0.2, 0.2]]), r"'circles' entry 0 must be \[x, y, r"),
    # The image field and the image file.
    Case("image a list", fields(image=["m.pgm"]), "'image' must be the image's file name"),
    Case("image missing", fields(image="nothere.pgm"), "map image not found", "nothere.pgm"),
    Case("image a directory", image_folder, "is a directory, not a file", "sub"),
    Case("image NUL in name", yaml_text(GOOD.replace("m.pgm", '"m\\0.pgm"')), "without NUL"),
    Case("image name too long", fields(image="x" * 5000), "cannot be opened", "xxxx"),
    Case("image empty", image(b""), "cannot read image", "m.pgm"),
    Case("image garbage", image(b"hello, world"), "cannot read image", "m.pgm"),
    Case("PGM truncated", image(pgm_bytes(room_grey())[:60]), "cannot read image", "m.pgm"),
    Case(
        "PGM 16-bit truncated",
        image(b"P5\n16 12\n65535\n" + b"\x00" * 20),
        "truncated 16-bit PGM",
        "m.pgm",
    ),
    Case("PGM bad header", image(b"P5\nabc def\n255\n"), "broken P5 header", "m.pgm"),
    Case("PGM no maxval", image(b"P5\n16 12"), "broken P5 header", "m.pgm"),
    Case("PGM maxval 0", image(b"P5\n16 12\n0\n" + b"\x00" * 192), "maxval must be in", "m.pgm"),
    Case("PGM width 0", image(b"P5\n0 12\n255\n"), "at least 1 x 1 pixels", "m.pgm"),
    Case("PGM plain, words", image(b"P2\n2 1\n65535\nx y\n"), "must be integers", "m.pgm"),
    Case("PGM oversized", image(b"P5\n100000 100000\n255\n"), "above the limit of", "m.pgm"),
    Case("PNG oversized", image(png_header(60000, 60000), "m.png"), "above the limit", "m.png"),
    Case("PNG truncated", image(TRUNCATED_PNG, "m.png"), "cannot read image", "m.png"),
    Case("PNG corrupt", image(bytes(BROKEN_PNG), "m.png"), "cannot read image", "m.png"),
    Case("float TIFF", image(float_tiff_bytes(), "m.tif"), "unsupported pixel format 'F'", "m.tif"),
    # Encodings.
    Case(
        "UTF-16 YAML", yaml_bytes(GOOD.encode("utf-16")), "must be UTF-8 text; this one is UTF-16"
    ),
    Case("UTF-16 no BOM", yaml_bytes(GOOD.encode("utf-16-le")), "not valid YAML"),
    Case("latin-1 bytes", yaml_bytes("image: m\xe9.pgm\n".encode("latin-1")), "must be UTF-8"),
    Case(
        "BOM, bad field",
        yaml_bytes(b"\xef\xbb\xbf" + GOOD.replace("0.05", "abc").encode()),
        "'resolution' must be a finite number",
    ),
    Case("NUL byte in YAML", yaml_bytes(GOOD.encode() + b"\x00\n"), "not valid YAML"),
    # Structure.
    Case("list 3000 deep", yaml_text(deep("[", "]")), "nests deeper than 16 levels"),
    Case("mapping 3000 deep", yaml_text(deep("{a: ", "}")), "nests deeper than 16 levels"),
    Case("billion laughs", yaml_text(laughs()), r"'origin' must be \[x, y, yaw\]"),
    Case(
        "self-containing origin",
        yaml_text(GOOD.replace("origin:", "o: &o [*o, 0]\norigin: *o\nx:")),
        r"'origin' must be \[x, y, yaw\] of finite numbers",
    ),
    Case("empty file", yaml_text(""), "expected a mapping of map_server fields, got NoneType"),
    Case("a number", yaml_text("42\n"), "expected a mapping of map_server fields, got int"),
    Case("a list", yaml_text("- image\n- m.pgm\n"), "expected a mapping .* got list"),
    Case("syntax error", yaml_text("image: [m.pgm\nresolution: 0.05\n"), r"not valid YAML \("),
    Case("tab indent", yaml_text("image: m.pgm\n\tresolution: 0.05\n"), "not valid YAML"),
    Case(
        "python tag",
        yaml_text(GOOD + "x: !!python/object/apply:os.system ['echo pwned']\n"),
        "not valid YAML .*could not determine a constructor",
    ),
    Case(
        "oversized YAML",
        yaml_text(GOOD + "#" * (1 << 20)),
        r"the map YAML is 1,048,\d{3} bytes, above the limit of 1,048,576 bytes",
    ),
    # The wrong kind of file.
    Case("YAML a directory", yaml_folder, "is a directory, not a file"),
    Case("YAML missing", lambda folder: folder / "nope.yaml", "not found"),
    Case("unknown suffix", yaml_bytes(GOOD.encode(), "m.txt"), "unknown map format '.txt'"),
    Case("bare PGM truncated", bare(pgm_bytes(room_grey())[:40]), "cannot read image", None, 0.05),
    Case(
        "bare PNG, 1e300 m",
        bare(png_bytes(room_grey()), "m.png"),
        r"must be in \[0.001",
        None,
        1e300,
    ),
    Case(
        "bare PGM, 0.1 mm", bare(pgm_bytes(room_grey())), r"must be in \[0.001, 100\]", None, 1e-4
    ),
]


def test_there_are_at_least_30_cases_each_named_once():
    assert len(CASES) >= 30
    assert len({c.name for c in CASES}) == len(CASES)


# ------------------------------------------------------------------------------- load_map
@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_load_map_refuses_in_one_line_naming_the_file(tmp_path, case):
    path = case.build(tmp_path)
    with pytest.raises((ValueError, FileNotFoundError)) as err:
        load_map(path, resolution=case.resolution)
    message = str(err.value)
    assert "\n" not in message and len(message) < 600, message
    assert (case.names or path.name) in message, message
    assert re.search(case.match, message), message


def mutations(data: bytes, seed: int, n: int) -> Iterator[bytes]:
    """``n`` seeded random corruptions of ``data``: bytes overwritten, a cut, or a slice
    repeated or dropped."""
    rng = random.Random(seed)
    for _ in range(n):
        out = bytearray(data)
        kind = rng.randrange(4)
        if kind == 0:
            for _ in range(rng.randint(1, 4)):
                out[rng.randrange(len(out))] = rng.randrange(256)
        elif kind == 1:
            del out[rng.randrange(len(out)) :]
        else:
            a = rng.randrange(len(out))
            b = min(len(out), a + rng.randint(1, 40))
            out[a:b] = out[a:b] * 3 if kind == 2 else b""
        yield bytes(out)


@pytest.mark.parametrize("target", ["m.yaml", "m.pgm", "m.png"])
def test_any_corruption_of_a_map_file_loads_or_fails_in_one_line(tmp_path, target):
    """The property: whatever a corrupted file holds, load_map returns a plan or raises
    ValueError/FileNotFoundError in one line, never another exception."""
    image_name = "m.png" if target == "m.png" else "m.pgm"
    good = {
        "m.yaml": yaml.safe_dump({**BASE, "image": image_name, "start": [0.4, 0.3, 0.0]}).encode(),
        "m.pgm": pgm_bytes(room_grey()),
        "m.png": png_bytes(room_grey()),
    }
    for k, data in enumerate(mutations(good[target], seed=k_seed(target), n=200)):
        for name in ("m.yaml", image_name):
            (tmp_path / name).write_bytes(data if name == target else good[name])
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # a corrupted yaw warns
                load_map(tmp_path / "m.yaml")
        except (ValueError, FileNotFoundError) as err:
            assert "\n" not in str(err) and len(str(err)) < 600, (k, data, str(err))


def k_seed(target: str) -> int:
    return zlib.crc32(target.encode())


# ----------------------------------------------------------------------------- the commands
def _command_lines(path: Path, resolution: float | None, out: Path) -> dict[str, list[str]]:
    """Every command that reads a map, on ``path``, with budgets that would make any work
    short (the checks must come first anyway)."""
    res = [] if resolution is None else ["--resolution", repr(resolution)]
    return {
        "show-map": ["show-map", "--map", str(path), *res, "--out", str(out)],
        "explore": [
            *("explore", "--map", str(path), *res, "--policy", "random", "--max-steps", "1"),
            *("--no-progress", "--out", str(out)),
        ],
        "evaluate": [
            *("evaluate", "--split", "none", "--maps", str(path), "--policies", "random"),
            *("--episodes", "1", "--max-steps", "1", "--workers", "1", "--no-gifs"),
            *("--out", str(out)),
        ],
    }


def test_the_commands_that_take_a_map_are_the_ones_checked():
    import re

    from cso_tutorial.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    taking = sorted(
        name
        for name, p in sub.choices.items()
        if any(re.fullmatch("--maps?", s) for a in p._actions for s in a.option_strings)
    )
    assert taking == sorted(_command_lines(Path("m.yaml"), None, Path("o")))


def test_the_command_lines_run_on_a_valid_map(tmp_path, capsys):
    """The control: on the room itself, each command line below does its (short) work."""
    path = fields()(tmp_path)
    for command, argv in _command_lines(path, None, tmp_path / "out").items():
        assert main(argv) == 0, (command, capsys.readouterr().err)
        assert (tmp_path / "out").is_dir()
        capsys.readouterr()


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_every_map_command_refuses_in_one_line_before_any_work(tmp_path, capsys, case):
    path = case.build(tmp_path)
    for command, argv in _command_lines(path, case.resolution, tmp_path / "out").items():
        assert main(argv) == 2, command
        captured = capsys.readouterr()
        lines = captured.err.splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: "), (command, captured.err)
        assert (case.names or path.name) in lines[0], (command, lines[0])
        assert "Traceback" not in captured.err and captured.out == "", command
        assert not (tmp_path / "out").exists(), command


# ---------------------------------------------------------------------- valid maps still load
def test_maps_at_the_limits_still_load(tmp_path):
    """The bounds are inclusive, and a BOM, anchors or a 16-deep document are fine."""
    for res in (mapio.MIN_RESOLUTION, mapio.MAX_RESOLUTION):
        assert load_map(fields(resolution=res)(tmp_path)).resolution == res
    corner = mapio.MAX_COORDINATE - 16 * 0.05
    assert load_map(fields(origin=[corner, -corner, 0.0])(tmp_path)).origin == (corner, -corner)
    bom = yaml_bytes(b"\xef\xbb\xbf" + GOOD.encode())(tmp_path)
    assert load_map(bom).resolution == 0.05
    anchors = GOOD.replace("origin:", "zero: &z 0.0\norigin: [*z, *z, *z]\nx:")
    assert load_map(yaml_text(anchors)(tmp_path)).origin == (0.0, 0.0)
    depth = mapio.MAX_YAML_DEPTH - 2  # the mapping and the 'extra' value count 2
    assert load_map(yaml_text(deep("[", "]", depth))(tmp_path)).resolution == 0.05
    with pytest.raises(ValueError, match="nests deeper than 16 levels"):
        load_map(yaml_text(deep("[", "]", depth + 1))(tmp_path))


def test_too_many_circles_are_refused(tmp_path, monkeypatch):
    monkeypatch.setattr(mapio, "MAX_CIRCLES", 2)
    path = fields(circles=[[0.2, 0.2, 0.01]] * 3)(tmp_path)
    with pytest.raises(ValueError, match=r"m\.yaml: field 'circles' has 3 entries, above the lim"):
        load_map(path)
    assert len(load_map(fields(circles=[[0.2, 0.2, 0.01]] * 2)(tmp_path)).circles) == 2


def test_show_map_of_resolution_1e300_writes_nothing(tmp_path, capsys):
    """It used to draw the PNG, print half its report, then fail with an OverflowError."""
    path = fields(resolution=1e300)(tmp_path)
    out = tmp_path / "out"
    assert main(["show-map", "--map", str(path), "--out", str(out)]) == 2
    captured = capsys.readouterr()
    assert captured.err == (
        f"error: {path}: field 'resolution' must be in [0.001, 100] metres per cell, got 1e+300\n"
    )
    assert captured.out == "" and not out.exists()
