"""planner.records: frozen dataclasses to JSON and back, and one-line errors that name the path."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import ClassVar, Mapping

import numpy as np
import pytest

from planner.errors import InputError
from planner.records import NOT_WRITTEN, RecordError, from_json, omitted, to_json


@dataclass(frozen=True)
class Leg:
    name: str
    speed_mps: float
    slots: tuple[int, ...]

    JSON_DERIVED: ClassVar[tuple[str, ...]] = ("fast",)

    @property
    def fast(self) -> bool:
        return self.speed_mps > 20.0


@dataclass(frozen=True)
class Doc:
    title: str
    legs: tuple[Leg, ...]
    energy_J: Mapping[str, float]
    point_m: tuple[float, float]
    seed: int | None
    note: str | None = omitted()
    rows: np.ndarray = field(default_factory=lambda: np.empty(0), metadata=NOT_WRITTEN)


def doc() -> Doc:
    return Doc("a", (Leg("x", 25.0, (1, 2)), Leg("y", float("nan"), ())), {"thrust": 1.5, "brake": float("inf")},
               (np.float64(3.0), -1.0), None, rows=np.arange(3.0))


def test_written_keys_are_the_fields_and_read_back_equal():
    data = to_json(doc())
    assert list(data) == ["title", "legs", "energy_J", "point_m", "seed"]  # note (None) omitted, rows not written
    assert data["legs"][0] == {"name": "x", "speed_mps": 25.0, "slots": [1, 2], "fast": True}
    assert data["legs"][1]["speed_mps"] is None and data["energy_J"]["brake"] is None  # JSON has no NaN / inf
    assert type(data["point_m"][0]) is float
    back = from_json(Doc, json.loads(json.dumps(data)), "doc 'x.json'")
    assert back.legs[0] == doc().legs[0] and math.isnan(back.legs[1].speed_mps)
    assert back.point_m == (3.0, -1.0) and back.seed is None and back.note is None and back.rows.size == 0
    assert to_json(back) == data


@pytest.mark.parametrize("change, message", [
    (lambda d: d["legs"][1].update(name=5), "doc 'x.json': legs[1].name: expected str, got 5"),
    (lambda d: d.update(colour="red"), "doc 'x.json': colour: unknown key"),
    (lambda d: d.pop("seed"), "doc 'x.json': seed: missing"),
    (lambda d: d.update(point_m=[1.0]), "doc 'x.json': point_m: expected a list of 2, got 1 items"),
    (lambda d: d["legs"][0].update(slots=[1, True]), "doc 'x.json': legs[0].slots[1]: expected an integer, got True"),
    (lambda d: d["energy_J"].update(thrust="1"), "doc 'x.json': energy_J.thrust: expected a number, got '1'"),
    (lambda d: d.update(seed=1.5), "doc 'x.json': seed: expected an integer, got 1.5"),
])
def test_a_document_that_does_not_fit_is_one_line_naming_the_path(change, message):
    data = json.loads(json.dumps(to_json(doc())))
    change(data)
    with pytest.raises(RecordError) as err:
        from_json(Doc, data, "doc 'x.json'")
    assert str(err.value).startswith(message) and "\n" not in str(err.value)
    assert isinstance(err.value, InputError)


def test_derived_properties_are_recomputed_not_read():
    data = json.loads(json.dumps(to_json(doc())))
    data["legs"][0]["fast"] = False  # a stale derived value in the file does not win
    assert from_json(Doc, data, "doc").legs[0].fast is True
