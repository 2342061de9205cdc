"""The bundled models checked as models, not as text (`mjcf.model.model_diff`, `python -m
mjcf.bundled --check`): a length moved by a nanometre is stale and named with its element,
attribute and both values; the last digit of a 17-digit number, where CPUs differ, is not."""

from __future__ import annotations

import dataclasses
import re
import shutil
from pathlib import Path

import pytest

from mjcf import bundled
from mjcf.bundled import BUNDLED, GENERATED, LOOP_RESIDUAL_TOL, main, stale_reasons
from mjcf.model.model_diff import ABSENT, model_differences, numbers_close, values_close

NANOMETRE = 1e-9  # [m]: the smallest moved length --check must name
_NUMBER = re.compile(r"(?<![\w.])-?\d+\.\d+(?:e[-+]?\d+)?(?![\w.])")


@pytest.fixture
def model_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A copy of the bundled model files that mjcf.bundled reads instead of its own."""
    for m in GENERATED.values():  # the several-input models in their subfolder too
        (tmp_path / m.file).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(m.path, tmp_path / m.file)
    monkeypatch.setattr(bundled, "MODEL_DIR", tmp_path)
    return tmp_path


def _seventeen_digits(token: str) -> bool:
    mantissa = token.lstrip("-").split("e")[0].replace(".", "").lstrip("0")
    return len(mantissa) == 17


def _last_digit_edited(token: str) -> str:
    mantissa, _, exponent = token.partition("e")
    d = int(mantissa[-1])
    edited = mantissa[:-1] + str(d - 1 if d == 9 else d + 1)
    return f"{edited}e{exponent}" if exponent else edited


@pytest.mark.parametrize("name", list(BUNDLED))
def test_committed_file_is_the_builders_model(name: str) -> None:
    assert stale_reasons(BUNDLED[name]) == []


def test_check_mode_passes(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--check"]) == 0
    assert capsys.readouterr().out.startswith("the bundled models are current:")


def test_the_last_digit_of_every_17_digit_number_is_not_stale(
    model_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    edited = 0
    for m in BUNDLED.values():
        path = model_dir / m.file
        text = path.read_text()
        new, n = _NUMBER.subn(
            lambda g: _last_digit_edited(g[0]) if _seventeen_digits(g[0]) else g[0], text
        )
        assert new != text
        path.write_text(new)
        edited += n
    assert edited > 100  # every file carries dozens of full-precision numbers
    assert main(["--check"]) == 0, capsys.readouterr().out


@pytest.mark.parametrize(
    ("element", "attribute", "old"),
    [
        # The crank's length l2 = 0.3 m: in the metadata, and at the crank tip's site.
        ('<numeric name="sim_validate:parameter:l2"', "data", "0.29999999999999999"),
        ('<site name="Q_crank"', "pos", "0.26989999999999997"),
    ],
)
def test_a_length_moved_by_a_nanometre_is_named_stale(
    model_dir: Path, capsys: pytest.CaptureFixture[str], element: str, attribute: str, old: str
) -> None:
    path = model_dir / "cylinder_crank.xml"
    text = path.read_text()
    (line,) = [ln for ln in text.splitlines() if ln.strip().startswith(element)]
    moved = repr(float(old) + NANOMETRE)
    path.write_text(text.replace(line, line.replace(f'"{old}', f'"{moved}')))
    assert main(["--check"]) == 1
    out = capsys.readouterr().out.splitlines()
    (stale,) = [ln for ln in out if ln.startswith("out of date:")]
    name = re.search(r'name="([^"]+)"', element)[1]  # type: ignore[index]
    assert "out of date: cylinder_crank.xml: mujoco/" in stale
    assert f"[{name}] {attribute}: " in stale
    assert old in stale and moved in stale, stale  # both values
    assert out[-1] == "run python -m mjcf.bundled to regenerate them from the builder"


def test_a_moved_parameter_of_the_builder_is_named_stale() -> None:
    """The other way round: the file as committed, the builder's l2 moved by 1 nm."""
    m = BUNDLED["cylinder-crank"]
    moved = dataclasses.replace(m, parameters={**m.parameters, "l2": 0.3 + NANOMETRE})
    reasons = stale_reasons(moved)
    assert reasons and all(r.startswith("out of date: cylinder_crank.xml: ") for r in reasons)
    # The first differences in document order (the pins' sizes scale with the links), then
    # how many more.
    assert len(reasons) == bundled.SHOWN + 1, reasons
    first = "mujoco/default/default[pin]/site size: '0.021611947921936717 0 0' (in the file)"
    assert first in reasons[0], reasons
    assert re.fullmatch(r"out of date: cylinder_crank.xml: and \d+ more differences", reasons[-1])


def test_a_builder_whose_loop_does_not_close_is_named(capsys: pytest.CaptureFixture[str]) -> None:
    m = BUNDLED["four-bar"]
    built = m.build()
    site = built.spec.site("B_coupler")
    site.pos = [site.pos[0] + 1e-6, site.pos[1], site.pos[2]]
    reasons = stale_reasons(m, built)
    assert "four_bar.xml: the builder's model opens its loops by 1e-06 m" in reasons[0]
    assert f"(> {LOOP_RESIDUAL_TOL:g} m)" in reasons[0]
    assert any("site[B_coupler] pos" in r for r in reasons[1:])


def test_a_missing_or_broken_file_is_stale(
    model_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (model_dir / "four_bar.xml").unlink()
    (model_dir / "excavator.xml").write_text("<mujoco><worldbody></mujoco>")
    assert main(["--check"]) == 1
    out = capsys.readouterr().out
    assert "out of date: four_bar.xml: cannot read it" in out
    assert "out of date: excavator.xml: not XML (mismatched tag: line 1" in out
    assert "Traceback" not in out


# --- the comparison itself ------------------------------------------------------------


def test_numbers_within_tolerance() -> None:
    assert numbers_close(0.3, 0.30000000000000004)
    assert numbers_close(0.0, -6e-17) and not numbers_close(0.0, 1e-14)
    assert not numbers_close(0.3, 0.3 + NANOMETRE)
    assert numbers_close(float("nan"), float("nan")) and not numbers_close(float("nan"), 0.0)
    assert values_close("0 -1 0", "-0 -1 6e-17")
    assert not values_close("0 -1", "0 -1 0") and not values_close("crank", "crank2")


def test_what_differs_is_named() -> None:
    a = '<mujoco><worldbody><body name="b"><geom name="g" size="0.1 0.2"/></body></worldbody>'
    a += "</mujoco>"
    same = a.replace("0.2", "0.20000000000000001")
    assert model_differences(a, same) == []
    (d,) = model_differences(a, a.replace("0.2", "0.2000001"))
    assert (d.where, d.what, d.reference, d.candidate) == (
        "mujoco/worldbody/body[b]/geom[g]",
        "size",
        "0.1 0.2",
        "0.1 0.2000001",
    )
    d1, d2 = model_differences(a, a.replace('name="g"', 'name="h"'))  # another element
    assert (d1.where, d1.candidate) == ("mujoco/worldbody/body[b]/geom[g]", ABSENT)
    assert (d2.where, d2.reference) == ("mujoco/worldbody/body[b]/geom[h]", ABSENT)
    (d,) = model_differences(a, a.replace("<geom", '<geom mass="1"'))
    assert (d.what, d.reference, d.candidate) == ("mass", ABSENT, "1")


def test_comments_compare_words_exactly_and_numbers_within_tolerance() -> None:
    a = "<mujoco><!-- at rest at s = 0.26. --><option/></mujoco>"
    assert model_differences(a, a.replace("0.26", "0.26000000000000001")) == []
    (d,) = model_differences(a, a.replace("0.26", "0.27"))
    assert (d.where, d.what) == ("mujoco/<!-- -->", "text")
    assert model_differences(a, a.replace("rest", "work"))
