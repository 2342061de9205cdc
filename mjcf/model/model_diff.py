"""Two MJCF texts compared as models, not as text: the same elements in the same order, the
same attributes, names and words, and every number equal to within RTOL relative (or ATOL
absolute near zero).

Text is the wrong test of a generated model: numpy's sin, cos and arccos pick SIMD code at
run time, so the 16th-17th significant digit of a builder's output differs between CPUs
(AVX2 against AVX-512) while the model is the same to 1e-16. A value that really moved (a
length changed by 1e-9 m) is named with the element, the attribute and both values.
"""

from __future__ import annotations

import difflib
import math
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass

# The builder's numbers differ by <= 1.3e-15 relative between CPUs (measured: 50 numbers of
# the bundled cylinder and slider cranks move with NPY_DISABLE_CPU_FEATURES="X86_V4"
# against AVX-512, none near zero): RTOL leaves ~3 decades of margin and is still 1e3
# below a 1e-9 m change of a 1 m link.
RTOL = 1e-12
# Near zero (a quaternion's -0 against 6e-17, a cos(pi/2)) relative error means nothing.
ATOL = 1e-15

_NUMBER = r"[-+]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][-+]?\d+)?"
_NUMBER_TOKEN = re.compile(rf"{_NUMBER}|[-+]?(?:inf|nan)", re.IGNORECASE)
_NUMBER_IN_TEXT = re.compile(f"({_NUMBER})")
_COMMENT = "<!-- -->"
ABSENT = "(absent)"


@dataclass(frozen=True)
class Difference:
    """One way two models differ: where (an element path), what (an attribute, `text`, or
    `element` for an element only one of them has) and the two values."""

    where: str  # e.g. "mujoco/worldbody/body[crank]/geom[crank]"
    what: str
    reference: str
    candidate: str

    def describe(self, reference: str = "reference", candidate: str = "candidate") -> str:
        """One line, e.g. `worldbody/body[crank] pos: "0 0 0.3" (file) against "0 0 0.31"
        (built)`."""
        return (
            f"{self.where} {self.what}: {self.reference!r} ({reference}) against "
            f"{self.candidate!r} ({candidate})"
        )


def numbers_close(a: float, b: float, *, rtol: float = RTOL, atol: float = ATOL) -> bool:
    """|a - b| <= max(rtol * max(|a|, |b|), atol); NaN equals NaN, infinities themselves."""
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    if math.isinf(a) or math.isinf(b):
        return a == b
    return abs(a - b) <= max(rtol * max(abs(a), abs(b)), atol)


def values_close(a: str, b: str, *, rtol: float = RTOL, atol: float = ATOL) -> bool:
    """Two attribute values alike: the same whitespace-separated tokens, numbers (whole
    tokens) within tolerance, every other token (names, words) exactly equal."""
    ta, tb = a.split(), b.split()
    if len(ta) != len(tb):
        return False
    for x, y in zip(ta, tb, strict=True):
        if _NUMBER_TOKEN.fullmatch(x) and _NUMBER_TOKEN.fullmatch(y):
            if not numbers_close(float(x), float(y), rtol=rtol, atol=atol):
                return False
        elif x != y:
            return False
    return True


def texts_close(a: str, b: str, *, rtol: float = RTOL, atol: float = ATOL) -> bool:
    """Two free texts (comments) alike: the same words, numbers inside them within
    tolerance (a comment may quote a computed value)."""
    pa, pb = _NUMBER_IN_TEXT.split(a.strip()), _NUMBER_IN_TEXT.split(b.strip())
    if len(pa) != len(pb):
        return False
    for k, (x, y) in enumerate(zip(pa, pb, strict=True)):
        if k % 2 and not numbers_close(float(x), float(y), rtol=rtol, atol=atol):
            return False
        if not k % 2 and " ".join(x.split()) != " ".join(y.split()):
            return False
    return True


def parse(text: str) -> ET.Element:
    """The element tree of an MJCF text, comments kept (ET.ParseError if it is not XML)."""
    parser = ET.XMLParser(target=ET.TreeBuilder(insert_comments=True))
    parser.feed(text)
    return parser.close()


def _is_comment(el: ET.Element) -> bool:
    # ElementTree marks a comment by the ET.Comment factory as its tag.
    tag: object = el.tag
    return tag is ET.Comment


def _key(el: ET.Element) -> tuple[str, str]:
    if _is_comment(el):
        return _COMMENT, ""
    return str(el.tag), el.get("name") or el.get("class") or ""


def _label(el: ET.Element) -> str:
    tag, name = _key(el)
    return f"{tag}[{name}]" if name else tag


def _compare_element(
    a: ET.Element, b: ET.Element, where: str, out: list[Difference], tol: tuple[float, float]
) -> None:
    rtol, atol = tol
    if _is_comment(a):
        if not texts_close(a.text or "", b.text or "", rtol=rtol, atol=atol):
            out.append(Difference(where, "text", (a.text or "").strip(), (b.text or "").strip()))
        return
    for attr in sorted(set(a.attrib) | set(b.attrib)):
        va, vb = a.get(attr), b.get(attr)
        if va is None or vb is None or not values_close(va, vb, rtol=rtol, atol=atol):
            out.append(
                Difference(where, attr, ABSENT if va is None else va, ABSENT if vb is None else vb)
            )
    if not texts_close(a.text or "", b.text or "", rtol=rtol, atol=atol):
        out.append(Difference(where, "text", (a.text or "").strip(), (b.text or "").strip()))
    _compare_children(list(a), list(b), where, out, tol)


def _compare_children(
    ca: list[ET.Element],
    cb: list[ET.Element],
    where: str,
    out: list[Difference],
    tol: tuple[float, float],
) -> None:
    """Children aligned by (tag, name) in order; those only one side has are named."""
    matcher = difflib.SequenceMatcher(None, [_key(c) for c in ca], [_key(c) for c in cb], False)
    for op, i1, i2, j1, j2 in matcher.get_opcodes():
        if op == "equal":
            for x, y in zip(ca[i1:i2], cb[j1:j2], strict=True):
                _compare_element(x, y, f"{where}/{_label(x)}", out, tol)
            continue
        for x in ca[i1:i2]:
            out.append(Difference(f"{where}/{_label(x)}", "element", "present", ABSENT))
        for y in cb[j1:j2]:
            out.append(Difference(f"{where}/{_label(y)}", "element", ABSENT, "present"))


def model_differences(
    reference: str, candidate: str, *, rtol: float = RTOL, atol: float = ATOL
) -> list[Difference]:
    """How the MJCF text `candidate` differs from `reference` as a model (empty if they are
    the same model to within the tolerances), in document order. ET.ParseError if either
    is not XML."""
    a, b = parse(reference), parse(candidate)
    out: list[Difference] = []
    if _key(a) != _key(b):
        return [Difference("", "root element", _label(a), _label(b))]
    _compare_element(a, b, _label(a), out, (rtol, atol))
    return out
