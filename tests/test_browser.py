"""The report in a real browser: headless Chromium loads it offline, logs no console error,
lays out every section and draws a first screen that is not blank.

Skipped when Chromium is not installed (``apt-get install chromium``), unless
``$RCTCERT_REQUIRE_BROWSER`` is set, as CI sets it: then a missing browser fails.
The screenshot is decoded by the small PNG reader below (zlib only, no imaging library).
"""

from __future__ import annotations

import copy
import json
import math
import os
import re
import shutil
import struct
import subprocess
import zlib
from collections import Counter
from pathlib import Path
from typing import Any

import pytest

from rctcert.report import write_report

SECTIONS = ["verdict", "inputs", "bounds", "thresholds", "audit", "mu", "tradeoff",
            "convergence", "checks", "provenance"]
PASS_GREEN = (0x1A, 0x7F, 0x37)  # the banner of a passing certificate (report CSS --pass)


def find_chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    return "/usr/bin/chromium" if Path("/usr/bin/chromium").exists() else None


REQUIRE = "RCTCERT_REQUIRE_BROWSER"
"""Set (CI sets it) to fail instead of skipping when Chromium is missing."""


@pytest.fixture(scope="session")
def browser() -> str:
    """The Chromium executable; skip (or fail, under $RCTCERT_REQUIRE_BROWSER) without one."""
    path = find_chromium()
    if path is None:
        if os.environ.get(REQUIRE):
            pytest.fail(f"{REQUIRE} is set but Chromium is not installed "
                        "(apt-get install chromium)")
        pytest.skip("Chromium is not installed (apt-get install chromium); "
                    "the browser checks need it")
    return path


def chromium(browser: str, url: str, profile: Path, *extra: str
             ) -> subprocess.CompletedProcess[str]:
    """One headless run, offline: every host name resolves to nowhere."""
    args = [browser, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
            "--no-first-run", "--disable-background-networking", "--disable-component-update",
            "--disable-sync", "--disable-extensions", "--host-resolver-rules=MAP * ~NOTFOUND",
            f"--user-data-dir={profile}", "--enable-logging=stderr", "--v=0",
            "--window-size=1280,900", *extra, url]
    return subprocess.run(args, capture_output=True, text=True, timeout=120, check=False)


def decode_png(data: bytes) -> tuple[int, int, list[bytes], int]:
    """(width, height, rows of pixel bytes, bytes per pixel) of an 8-bit RGB(A) PNG."""
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
    pos, idat = 8, []
    width = height = bpp = 0
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos:pos + 4])
        kind, body = data[pos + 4:pos + 8], data[pos + 8:pos + 8 + length]
        pos += 12 + length
        if kind == b"IHDR":
            width, height, depth, ctype, _, _, interlace = struct.unpack(">IIBBBBB", body)
            assert depth == 8 and interlace == 0 and ctype in (2, 6), (depth, ctype, interlace)
            bpp = 3 if ctype == 2 else 4
        elif kind == b"IDAT":
            idat.append(body)
        elif kind == b"IEND":
            break
    raw = zlib.decompress(b"".join(idat))
    stride = width * bpp
    rows: list[bytes] = []
    prev = bytearray(stride)
    for y in range(height):
        f = raw[y * (stride + 1)]
        line = bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        for x in range(stride):
            a = line[x - bpp] if x >= bpp else 0
            b = prev[x]
            c = prev[x - bpp] if x >= bpp else 0
            if f == 1:
                line[x] = (line[x] + a) & 255
            elif f == 2:
                line[x] = (line[x] + b) & 255
            elif f == 3:
                line[x] = (line[x] + (a + b) // 2) & 255
            elif f == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                line[x] = (line[x] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
        rows.append(bytes(line))
        prev = line
    return width, height, rows, bpp


def colours(rows: list[bytes], bpp: int, step: int = 2) -> Counter[tuple[int, int, int]]:
    """How often each RGB colour occurs, on every ``step``-th pixel of every ``step``-th row."""
    count: Counter[tuple[int, int, int]] = Counter()
    for row in rows[::step]:
        for x in range(0, len(row), bpp * step):
            count[(row[x], row[x + 1], row[x + 2])] += 1
    return count


def console_errors(stderr: str) -> list[str]:
    return [line for line in stderr.splitlines()
            if "CONSOLE" in line or "Uncaught" in line or "Refused to" in line]


@pytest.fixture(scope="module")
def reports(specs_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """report.html of a real planar run, and of the same run with every future field."""
    from rctcert.check import check
    from rctcert.spec import load_spec

    spec = load_spec(specs_dir / "planar_2link.toml", {"sampling.samples": 256})
    cert: dict[str, Any] = json.loads(check(spec).certificate.to_json())
    future = copy.deepcopy(cert)
    t = [0.05 * i for i in range(100)]
    future["checks"] = {
        "corollary2_sdp": {"status": "pass", "k_min": 1.2e4, "margin": 2.4, "samples": 256},
        "riccati_frozen": {"status": "pass", "max_ratio": 0.4},
        "riccati_trajectories": {"status": "fail", "max_ratio": 1.1},
        "simulation": {"status": "pass", "scenarios": 8, "worst_seed": 3,
                       "traces": {"seed 3": {"t": t, "s_norm": [math.exp(-x) for x in t],
                                             "L_dev": [0.5 * (1 - math.exp(-x)) for x in t]}}},
    }
    root = tmp_path_factory.mktemp("browser")
    return {"today": write_report(cert, root / "today"),
            "future": write_report(future, root / "future")}


@pytest.mark.parametrize("variant", ["today", "future"])
def test_first_screen_is_drawn_without_console_errors(browser: str, reports: dict[str, Path],
                                                      variant: str, tmp_path: Path) -> None:
    png = tmp_path / "first-screen.png"
    run = chromium(browser, reports[variant].as_uri(), tmp_path / "profile", f"--screenshot={png}")
    assert png.is_file(), f"no screenshot (exit {run.returncode}):\n{run.stderr[-3000:]}"
    assert console_errors(run.stderr) == [], run.stderr[-3000:]
    width, height, rows, bpp = decode_png(png.read_bytes())
    assert (width, height) == (1280, 900)
    count = colours(rows, bpp)
    total = sum(count.values())
    _, most = count.most_common(1)[0]
    assert len(count) > 50, f"only {len(count)} colours: the page looks blank"
    assert most / total < 0.97, f"{most / total:.1%} of the screen is one colour"
    near_green = sum(n for (r, g, b), n in count.items()
                     if abs(r - PASS_GREEN[0]) + abs(g - PASS_GREEN[1])
                     + abs(b - PASS_GREEN[2]) < 24)
    assert near_green / total > 0.03, "the PASS banner is not on the first screen"


@pytest.mark.parametrize("variant", ["today", "future"])
def test_the_browser_lays_out_every_section_and_plot(browser: str, reports: dict[str, Path],
                                                     variant: str, tmp_path: Path) -> None:
    source = reports[variant].read_text(encoding="utf-8")
    run = chromium(browser, reports[variant].as_uri(), tmp_path / "profile", "--dump-dom")
    assert run.returncode == 0, run.stderr[-3000:]
    dom = run.stdout
    assert re.findall(r'<section id="([^"]+)"', dom) == SECTIONS
    assert dom.count("<svg") == source.count("<svg") > 10
    assert console_errors(run.stderr) == [], run.stderr[-3000:]
