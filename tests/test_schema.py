"""gfid_moo.schema: a file's contents are read into its typed schema or refused naming the file and key."""
from __future__ import annotations

import dataclasses
import math
import typing

import pytest

from gfid_moo.greybox.model_file import ModelFile
from gfid_moo.schema import SchemaError, entry, read, write
from gfid_moo.study.run_file import RunFile


@dataclasses.dataclass(frozen=True, kw_only=True)
class Point:
    x: float = entry("abscissa")
    label: str | None = entry("optional label", default=None, omit_none=True)


@dataclasses.dataclass(frozen=True, kw_only=True)
class Shape:
    name: str = entry("its name", nonempty=True)
    sides: int = entry("number of sides", low=3, high=12)
    points: list[Point] = entry("its corners", nonempty=True)
    tags: dict[str, int] = entry("counts", default={})
    span: tuple[int, list[float]] | None = entry("a pair", default=None)


GOOD = {"name": "tri", "sides": 3, "points": [{"x": 0.0}, {"x": 1, "label": "b"}], "span": [2, [0.5]]}


def test_a_valid_value_is_read_typed_and_written_back_as_it_was():
    shape = read(Shape, GOOD, "f.json")
    assert shape.points[1] == Point(x=1.0, label="b") and isinstance(shape.points[1].x, float)
    assert shape.span == (2, [0.5]) and shape.tags == {}
    assert write(shape) == {**GOOD, "points": [{"x": 0.0}, {"x": 1.0, "label": "b"}], "tags": {}}


@pytest.mark.parametrize("change, words", [
    (lambda v: v.pop("sides"), "f.json: missing key 'sides'"),
    (lambda v: v.update(sides=2), "key 'sides' must be in [3, 12], got 2"),
    (lambda v: v.update(sides=3.0), "key 'sides' must be an integer"),
    (lambda v: v.update(sides=True), "key 'sides' must be an integer"),
    (lambda v: v.update(name=""), "key 'name' must not be empty"),
    (lambda v: v.update(points=[]), "key 'points' must be a non-empty list"),
    (lambda v: v.update(points=[{"x": "1"}]), "key 'points[0].x' must be a number"),
    (lambda v: v.update(points=[{"x": math.inf}]), "key 'points[0].x': inf is not a finite number"),
    (lambda v: v.update(points=[{}]), "missing key 'points[0].x'"),
    (lambda v: v.update(tags={"a": "b"}), "key 'tags.a' must be an integer"),
    (lambda v: v.update(span=[1]), "key 'span' must be a list of 2 items"),
])
def test_a_bad_value_is_refused_naming_file_and_key(change, words):
    value = {**GOOD, "points": [dict(p) for p in GOOD["points"]]}
    change(value)
    with pytest.raises(SchemaError) as error:
        read(Shape, value, "f.json")
    assert words in str(error.value)


def test_non_finite_numbers_pass_where_the_file_allows_them_and_the_error_class_is_the_callers():
    value = {**GOOD, "points": [{"x": math.nan}]}
    assert math.isnan(read(Shape, value, "f.json", finite=False).points[0].x)

    class FileError(ValueError):
        pass

    with pytest.raises(FileError, match="f.json: missing key 'name'"):
        read(Shape, {}, "f.json", error=FileError)


def nested_schemas(kind):
    """The schema dataclasses a field type names (inside lists, dicts, tuples and optionals)."""
    if dataclasses.is_dataclass(kind):
        yield kind
    for arg in typing.get_args(kind):
        yield from nested_schemas(arg)


@pytest.mark.parametrize("schema", [ModelFile, RunFile])
def test_every_key_of_the_file_schemas_says_what_it_holds(schema):
    seen, todo = set(), [schema]
    while todo:
        cls = todo.pop()
        seen.add(cls)
        for field in dataclasses.fields(cls):
            assert field.metadata.get("doc"), f"{cls.__name__}.{field.name} has no doc"
        todo += [k for kind in typing.get_type_hints(cls).values() for k in nested_schemas(kind) if k not in seen]
    assert len(seen) > 1
