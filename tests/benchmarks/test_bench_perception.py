import cv2
import numpy as np

from sevnav.perception.runtime import cpu_has_native_bf16


def test_widths_variants_segmenter_and_trained_model(run_script, bundled_weights, tmp_path):
    images = tmp_path / "frames"
    images.mkdir()
    frame = np.random.default_rng(0).integers(0, 256, (48, 96, 3), dtype=np.uint8)
    cv2.imwrite(str(images / "f0.png"), frame)
    out = run_script(
        "bench_perception.py",
        *("--repeats", "1", "--warmup", "0", "--threads", "1", "--matmul", "64"),
        *("--widths", "0.125", "--size", "32x64"),
        *("--weights", bundled_weights, "--images", images, "--max-images", "1"),
    ).stdout
    assert out.startswith("torch ") and "threads 1" in out.splitlines()[0]
    assert "input 1×1×32×64; 1 timed forwards after 0 warm-up" in out
    assert "| width | variant | median ms | min ms | conv GFLOP | GFLOP/s | of matmul |" in out
    variants = [r.split("|")[2].strip() for r in out.splitlines() if r.startswith("| 0.125 |")]
    # the end-to-end row shows the Segmenter's default bf16, which follows the CPU and torch build
    assert variants == ["fp32", "channels_last", "channels_last+bf16", str(cpu_has_native_bf16())]
    assert "| width | bf16 | median ms |" in out
    assert "Trained model Segmenter(" in out and "on 1 frames of" in out
