"""Make the pictures of docs/lab-setup.md with the tools themselves (`make pictures`).

Runs the lab-setup commands on the virtual bench and on synthetic footage and writes small
PNGs into docs/img/: the printed board and markers (rasterised by PDFium), a calibration view
with its detected corners, the lab check's coverage picture and the latency plot.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
IMG = ROOT / "docs" / "img"
sys.path.insert(0, str(ROOT))


def gapbench(*args: str) -> None:
    subprocess.run([sys.executable, "-m", "bench.cli", *args], check=True, cwd=ROOT)


def pdf_page(pdf: Path, page: int, width_px: int) -> np.ndarray:
    import pypdfium2 as pdfium

    doc = pdfium.PdfDocument(str(pdf))
    p = doc[page]
    scale = width_px / p.get_size()[0]
    return np.array(p.render(scale=scale, grayscale=True).to_pil())


def main() -> None:
    from bench.twin.client import TwinProcess
    from tests.bench.board_video import BoardFilm, Lens

    IMG.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        gapbench("camera", "board", "--out", str(tmp / "board.pdf"))
        cv2.imwrite(str(IMG / "board.png"), pdf_page(tmp / "board.pdf", 0, 700))
        lens = Lens()
        film = BoardFilm(lens, (7, 5), 40.0, 30.0, "DICT_5X5_100")
        R, t = film.pose((560, 330), 560, (0.4, -0.3), 0.3)
        frame = film.render(R, t, np.random.default_rng(1))
        board = cv2.aruco.CharucoBoard((7, 5), 40.0, 30.0, cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_5X5_100))
        cc, ci, _, _ = cv2.aruco.CharucoDetector(board).detectBoard(frame)
        view = cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR)
        for x, y in ([] if cc is None else cc.reshape(-1, 2)):
            cv2.circle(view, (int(round(x * 8)), int(round(y * 8))), 6 * 8, (0, 0, 255), 2, cv2.LINE_AA, shift=3)
        cv2.imwrite(str(IMG / "calibration-view.jpg"), cv2.resize(view, (640, 360), interpolation=cv2.INTER_AREA),
                    [cv2.IMWRITE_JPEG_QUALITY, 80])
        lab = tmp / "lab.toml"
        with TwinProcess(reality="thesis-like", robots={"pred": None, "prey": None}, lab_out=lab) as twin:
            gapbench("markers", "--lab", str(lab), "--out", str(tmp / "markers.pdf"))
            import pypdfium2 as pdfium

            n = len(pdfium.PdfDocument(str(tmp / "markers.pdf")))
            cv2.imwrite(str(IMG / "markers.png"), pdf_page(tmp / "markers.pdf", 0, 420))
            cv2.imwrite(str(IMG / "layout.png"), pdf_page(tmp / "markers.pdf", n - 1, 420))
            gapbench("camera", "latency", "--camera", twin.camera, "--lab", str(lab), "--port", twin.ports["pred"],
                     "--seconds", "10", "--plot", str(IMG / "latency.png"), "--json", str(tmp / "lat.json"))
            print(json.loads((tmp / "lat.json").read_text()))
            subprocess.run([sys.executable, "-m", "bench.cli", "lab", "check", "--camera", twin.camera, "--lab",
                            str(lab), "--seconds", "3", "--report", str(tmp / "check")], cwd=ROOT)
            img = cv2.imread(str(tmp / "check" / "coverage.jpg"))
            cv2.imwrite(str(IMG / "lab-check.jpg"), cv2.resize(img, (640, 360), interpolation=cv2.INTER_AREA),
                        [cv2.IMWRITE_JPEG_QUALITY, 80])
    for f in sorted(IMG.iterdir()):
        print(f"{f.relative_to(ROOT)}: {f.stat().st_size // 1024} KB")


if __name__ == "__main__":
    main()
