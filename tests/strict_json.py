"""json.loads that fails the test on NaN/Infinity: the CLI's JSON must be strict JSON."""

import json

import pytest


def _refuse(constant):
    pytest.fail(f"not valid JSON: {constant}")


def loads(text):
    return json.loads(text, parse_constant=_refuse)
