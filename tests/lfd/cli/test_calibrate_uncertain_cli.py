"""Uncertain calibrations exit 1 through the real CLI: the tone solve, and a told camera
distance's 1σ (``--camera-distance MM±SD``) in the lens's uncertainty."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from calibration.viewpoint import nominal_distance_mm
from lfd.cli import main
from lfd.profiles import load_profile_file, load_template, save_profile_file

#: The small Portrait-like panel of tests/lfd/cli/test_calibrate_cli.py, its true lens.
TRUE_LENS = {"pitch": 105.12, "slope": -7.1423, "center": 0.4735}


@pytest.fixture
def true_file(tmp_path: Path) -> Path:
    template = load_template("lkg-portrait")
    small = template.model_dump(mode="json")
    small["panel"].update(width=640, height=480)
    small["lens"].update(TRUE_LENS)
    path = tmp_path / "true.json"
    save_profile_file(template.model_validate(small), path)
    return path


def _tone(true: Path, tmp_path: Path, name: str, *camera: str) -> tuple[Path, Path]:
    patterns = tmp_path / "tone"
    if not patterns.exists():
        assert main(["calibrate", "tone", "patterns", "--profile", str(true), "--out",
                     str(patterns), "--levels", "4", "--no-brackets"]) == 0  # fmt: skip
    captures = tmp_path / name
    settings = ("width=800", "height=600", *camera)
    assert main(["calibrate", "tone", "simulate", "--profile", str(true), "--patterns",
                 str(patterns), "--out", str(captures),
                 *(p for s in settings for p in ("--set", s))]) == 0  # fmt: skip
    return patterns, captures


def test_tone_solve_exits_1_when_its_sigma_misses_the_tone_target(  # type: ignore[no-untyped-def]
    true_file: Path, tmp_path: Path, capsys
) -> None:
    # A clean capture: every channel's 1σ is a small fraction of ΔE00 0.5, exit 0.
    patterns, clean = _tone(true_file, tmp_path, "clean")
    out = tmp_path / "clean.json"
    capsys.readouterr()
    assert main(["calibrate", "tone", "solve", "--profile", str(true_file), "--patterns",
                 str(patterns), "--captures", str(clean), "--out", str(out)]) == 0  # fmt: skip
    printed = capsys.readouterr()
    assert printed.err == "" and "1σ as colour: red ΔE00 " in printed.out
    assert "uncertain" not in (load_profile_file(out).provenance.notes or "")
    # Dark and noisy: white 4 % of full scale over ambient light, a 600 e⁻ sensor. The
    # solve still succeeds (no clipping, the channels add up) but its 1σ costs more than
    # ΔE00 0.5 at mid-grey: written for a next pass, one line naming the cause, exit 1.
    _, noisy = _tone(true_file, tmp_path, "noisy", "exposure=0.04", "ambient=0.05",
                     "full_well_e=600")  # fmt: skip
    out = tmp_path / "noisy.json"
    report = tmp_path / "noisy-report.json"
    capsys.readouterr()
    status = main(["calibrate", "tone", "solve", "--profile", str(true_file), "--patterns",
                   str(patterns), "--captures", str(noisy), "--out", str(out),
                   "--report", str(report)])  # fmt: skip
    printed = capsys.readouterr()
    assert status == 1
    err = printed.err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("lfd: uncertain: tone red ± ΔE00 "), err
    assert "(target 0.5): the photos' noise" in err[0] and "raise the exposure" in err[0]
    assert f"{out} is written for a next pass" in err[0]
    written = load_profile_file(out)
    assert written.colour is not None
    assert "uncertain: tone red" in (written.provenance.notes or "")
    data = json.loads(report.read_text())
    assert data["uncertain"] and max(data["sigma_delta_e"].values()) > data["target_delta_e"]
    # The truth (gamma 2.2) lies within the reported uncertainty: uncertain, not wrong.
    for name in ("red", "green", "blue"):
        fit = data["channels"][name]
        assert abs(fit["gamma"] - 2.2) <= 2 * fit["gamma_sigma"], (name, fit["gamma"])


def _lens_run(true: Path, tmp_path: Path, distance_mm: float) -> tuple[Path, Path]:
    """Patterns from the true lens (one pass meets the targets), photographed face-on
    from ``distance_mm``, PNG."""
    patterns = tmp_path / "patterns"
    assert main(["calibrate", "patterns", "--profile", str(true), "--out", str(patterns)]) == 0
    captures = tmp_path / "captures"
    camera = tmp_path / "camera.json"
    camera.write_text(json.dumps({"width": 800, "height": 600, "distance_mm": distance_mm}))
    assert main(["calibrate", "simulate", "--profile", str(true), "--patterns",
                 str(patterns), "--out", str(captures), "--camera", str(camera)]) == 0  # fmt: skip
    return patterns, captures


def test_a_told_distance_5_percent_off_with_its_sd_is_uncertain_never_wrong(  # type: ignore[no-untyped-def]
    true_file: Path, tmp_path: Path, capsys
) -> None:
    true = load_profile_file(true_file)
    nominal = nominal_distance_mm(640, 480, true.panel.dpi)
    patterns, captures = _lens_run(true_file, tmp_path, 1.05 * nominal)
    sd = 0.05 * nominal  # the tape said the nominal distance, to 5 % (1σ)

    def solve(name: str, distance: str, *extra: str) -> tuple[int, dict, list[str]]:
        report = tmp_path / f"{name}.json.report"
        capsys.readouterr()
        status = main(["calibrate", "solve", "--profile", str(true_file), "--patterns",
                       str(patterns), "--captures", str(captures), "--out",
                       str(tmp_path / f"{name}.json"), "--report", str(report),
                       "--camera-offset", "0", "0", "--camera-distance", distance, *extra])  # fmt: skip
        return status, json.loads(report.read_text()), capsys.readouterr().err.splitlines()

    status, data, err = solve("sd", f"{nominal:.3f}±{sd:.3f}")
    est, sigma = data["estimate"], data["uncertainty"]
    pitch_error = abs(est["pitch"] / TRUE_LENS["pitch"] - 1)
    centre_error = abs((est["center"] - TRUE_LENS["center"] + 0.5) % 1 - 0.5)
    # The 5 % error is the told 1σ: the reported σ covers the real error ...
    assert pitch_error <= 2 * sigma["pitch"] / est["pitch"], (pitch_error, sigma)
    assert centre_error <= 2 * sigma["center"], (centre_error, sigma)
    assert data["viewpoint"]["source"] == f"told (distance ± {round(sd, 3):g} mm)"
    assert data["viewpoint"]["lens_uncertainty"]["pitch"] > 0
    # ... and misses the pitch's target, so the command says uncertain and why (exit 1).
    assert status == 1 and len(err) == 1, err
    assert err[0].startswith("lfd: uncertain: pitch ± ")
    assert "the told camera distance is known to ±" in err[0]
    assert "--camera-distance MM±SD" in err[0]
    # The same σ as its own option; both at once is a usage error (exit 2).
    status2, data2, _ = solve("sd2", f"{nominal:.3f}", "--camera-distance-sd", f"{sd:.3f}")
    assert status2 == 1 and data2["uncertainty"] == pytest.approx(data["uncertainty"])
    assert main(["calibrate", "solve", "--profile", str(true_file), "--patterns", str(patterns),
                 "--captures", str(captures), "--out", str(tmp_path / "x.json"),
                 "--camera-distance", "400±5", "--camera-distance-sd", "5"]) == 2  # fmt: skip
    # Told without a σ, the distance is exact as before and a note says so: the 5 % error
    # then passes as a wrong answer, which is why the σ is worth giving.
    _, data3, err3 = solve("exact", f"{nominal:.3f}")
    assert err3[0].startswith("lfd: note: the told --camera-distance is taken as exact")
    assert data3["uncertainty"]["pitch"] < data["uncertainty"]["pitch"] / 5


def test_the_told_distance_sigma_matches_solving_at_either_end(
    true_file: Path, tmp_path: Path
) -> None:
    # The propagated σ (first order, equation (1)) against a plain reference: the lens
    # solved with the camera told at D − σ and at D + σ, half the difference.
    from calibration.patterns import PatternManifest
    from calibration.solve import read_captures, solve_lens
    from calibration.viewpoint import Viewpoint

    true = load_profile_file(true_file)
    nominal = nominal_distance_mm(640, 480, true.panel.dpi)
    patterns, captures_dir = _lens_run(true_file, tmp_path, nominal)
    manifest = PatternManifest.read(patterns)
    captures = read_captures(captures_dir, manifest.names())
    sd = 0.03 * nominal

    def solved(distance: float):  # type: ignore[no-untyped-def]
        return solve_lens(manifest, captures, viewpoint=Viewpoint((0.0, 0.0), distance))

    centre = solved(nominal)
    spread = centre.with_told_distance_sigma(sd, manifest.profile).viewpoint_uncertainty
    near, far = solved(nominal - sd), solved(nominal + sd)
    half = {
        "pitch": abs(far.estimate.pitch - near.estimate.pitch) / 2,
        "center": abs((far.estimate.center - near.estimate.center + 0.5) % 1 - 0.5) / 2,
        "angle_degrees": abs(far.estimate.angle_degrees - near.estimate.angle_degrees) / 2,
    }
    assert spread["pitch"] == pytest.approx(half["pitch"], rel=0.1)
    assert spread["center"] == pytest.approx(half["center"], rel=0.1, abs=2e-4)
    assert spread["angle_degrees"] <= 1e-3 + 1.1 * half["angle_degrees"]
    # A σ of 0 changes nothing; a position from the markers has no told distance.
    assert centre.with_told_distance_sigma(0.0, manifest.profile) is centre
    with pytest.raises(ValueError, match="told"):
        solve_lens(manifest, captures).with_told_distance_sigma(1.0, manifest.profile)


def test_the_live_path_takes_the_told_distance_sigma_and_does_not_store(  # type: ignore[no-untyped-def]
    true_file: Path, tmp_path: Path, capsys, monkeypatch
) -> None:
    # A simulated camera at the nominal position, told to be there to ±5 % of the
    # distance: that σ alone misses the pitch's target, so the lens is uncertain (exit 1),
    # written to --out with the σ in its provenance, and not stored.
    from lfd.profiles import ProfileStore

    true = load_profile_file(true_file)
    nominal = nominal_distance_mm(640, 480, true.panel.dpi)
    store, out = tmp_path / "store", tmp_path / "live.json"
    monkeypatch.setenv("LFD_PROFILE_DIR", str(store))
    capsys.readouterr()
    status = main(["calibrate", "--camera", f"sim:{true_file}", "--profile", str(true_file),
                   "--no-window", "--passes", "1", "--no-tone", "--out", str(out), "--store",
                   "--serial", "LKG-SIM-8", "--sim-set", "width=800", "--sim-set", "height=600",
                   "--camera-offset", "0", "0",
                   "--camera-distance", f"{nominal:.2f}+-{0.05 * nominal:.2f}"])  # fmt: skip
    printed = capsys.readouterr()
    assert status == 1
    last = printed.err.strip().splitlines()[-1]
    assert last.startswith("lfd: uncertain: pitch ± ") and "told camera distance" in last, last
    assert "not stored: the lens is uncertain" in printed.out
    sigma = load_profile_file(out).provenance.uncertainty
    assert sigma["pitch"] / TRUE_LENS["pitch"] > 1e-5  # the told σ is in the written profile
    assert ProfileStore(store).serials() == []
