"""Loading YAML configuration: clear errors, a parsed file reused while unchanged, never shared."""

from __future__ import annotations

import os

import pytest

from svip.config import ConfigError, load_yaml


def test_each_caller_gets_its_own_copy_and_a_changed_file_is_read_again(tmp_path) -> None:
    path = tmp_path / "settings.yaml"
    path.write_text("search: {weight: 2, goals: [a, b]}\n")
    first = load_yaml(path)
    first["search"]["goals"].append("c")  # a caller changing what it got
    assert load_yaml(path) == {"search": {"weight": 2, "goals": ["a", "b"]}}
    path.write_text("search: {weight: 3, goals: [a]}\n")
    stat = path.stat()  # an edit within one mtime tick: the mtime moved on explicitly
    os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns + 1_000_000))
    assert load_yaml(path)["search"] == {"weight": 3, "goals": ["a"]}


def test_bad_files_name_the_file(tmp_path) -> None:
    with pytest.raises(ConfigError, match="not found"):
        load_yaml(tmp_path / "missing.yaml")
    (tmp_path / "bad.yaml").write_text("a: [1, 2\n")
    with pytest.raises(ConfigError, match=r"bad\.yaml: not valid YAML"):
        load_yaml(tmp_path / "bad.yaml")
    (tmp_path / "list.yaml").write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError, match="expected a mapping"):
        load_yaml(tmp_path / "list.yaml")
