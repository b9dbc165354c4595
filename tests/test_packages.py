"""The packages' public names: each is what its module defines, loaded only when asked for."""

from __future__ import annotations

import importlib
import subprocess
import sys
import types

import pytest


@pytest.mark.parametrize("package", ["neme.io", "neme.classifier", "neme.evaluation"])
def test_every_exported_name_is_its_modules_object_never_a_submodule(package):
    pkg = importlib.import_module(package)
    for name in pkg.__all__:
        value = getattr(pkg, name)
        assert type(value).__name__ != "module", f"{package}.{name} is a module"
        if isinstance(value, (type, types.FunctionType)):  # defined in the module it names
            assert getattr(importlib.import_module(value.__module__), name) is value
    with pytest.raises(AttributeError, match=f"module '{package}' has no attribute 'nope'"):
        pkg.nope  # noqa: B018


def test_importing_the_packages_does_not_import_torch():
    code = "import sys, neme.classifier, neme.evaluation, neme.io; print('torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
