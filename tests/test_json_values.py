"""analysis.json_values: the one numpy -> JSON conversion of every output."""

import json
import math

import numpy as np
import pytest

from analysis.json_values import attribute_text, json_text, jsonable

import strict_json


def test_strict_json_has_null_for_non_finite_and_plain_python_types():
    obj = {"a": np.array([1.0, np.nan, np.inf]), "n": np.int32(7), "b": np.bool_(True),
           "t": (np.float64(-np.inf), 2.5), 3: "key made a string"}
    plain = jsonable(obj)
    assert plain == {"a": [1.0, None, None], "n": 7, "b": True, "t": [None, 2.5],
                     "3": "key made a string"}
    assert type(plain["n"]) is int and type(plain["b"]) is bool
    text = json_text(obj)
    # a strict parser (no NaN/Infinity constants) reads it back
    back = strict_json.loads(text)
    assert back == plain


def test_attribute_text_keeps_non_finite_values_and_sorts_keys():
    text = attribute_text({"z": np.float64(np.nan), "a": np.array([np.inf, 1]), "m": np.int64(2)})
    assert text.index('"a"') < text.index('"m"') < text.index('"z"')
    back = json.loads(text)
    assert math.isnan(back["z"]) and back["a"] == [math.inf, 1.0] and back["m"] == 2


def test_objects_json_cannot_hold_are_refused():
    with pytest.raises(TypeError, match="not JSON serialisable: object"):
        attribute_text({"x": object()})
    with pytest.raises(TypeError):
        json_text({"x": object()})
