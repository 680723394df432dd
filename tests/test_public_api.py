"""The public API listed in stewart.__all__ resolves, and unknown names fail clearly."""

import pytest

import stewart


def test_every_public_name_resolves():
    for name in stewart.__all__:
        assert getattr(stewart, name) is not None


def test_unknown_name_raises_attribute_error():
    with pytest.raises(AttributeError, match="no attribute 'nonexistent'"):
        stewart.nonexistent  # noqa: B018
