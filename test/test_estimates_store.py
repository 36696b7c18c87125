"""Saved estimates (estimates_store.py): atomic save, checked load, refusal of unusable paths."""

import json
import os

import pytest

from marine_adaptive_control import estimates_store as store

pytestmark = pytest.mark.offline

NAMES = ["m", "d0", "T"]


def test_save_then_load_round_trip_and_nothing_else_left(tmp_path):
    path = tmp_path / "est.json"
    store.save(str(path), "rov_surge", NAMES, [2.5, 0.75, 0.9], 12)
    assert json.loads(path.read_text()) == {"vehicle": "rov_surge", "estimates": {"m": 2.5, "d0": 0.75, "T": 0.9},
                                            "steps": 12}
    assert store.load(str(path), "rov_surge", NAMES) == [2.5, 0.75, 0.9]
    assert sorted(os.listdir(tmp_path)) == ["est.json"]


def test_a_directory_is_refused_before_the_run_and_a_failed_save_leaves_no_tmp(tmp_path):
    d = tmp_path / "dir"
    d.mkdir()
    with pytest.raises(store.StoreError, match="is a directory"):
        store.check_path(str(d))
    with pytest.raises(store.StoreError, match="does not exist"):
        store.check_path(str(tmp_path / "no" / "est.json"))
    store.check_path(str(tmp_path / "est.json"))          # a new file in an existing directory is fine
    with pytest.raises(OSError):
        store.save(str(d), "rov_surge", NAMES, [1.0, 1.0, 1.0], 1)     # os.replace onto a directory
    assert sorted(os.listdir(tmp_path)) == ["dir"] and os.listdir(d) == []


@pytest.mark.parametrize("content, match", [
    ('{"vehicle": "nomoto_ship", "estimates": {}}', "saved for vehicle 'nomoto_ship'"),
    ('{"vehicle": "rov_surge", "estimates": {"m": 1.0}}', "KeyError"),
    ('{"vehicle": "rov_surge", "estimates": {"m": 1.0, "d0": "x", "T": 1.0}}', "ValueError"),
    ('{"vehicle": "rov_surge", "estimates": {"m": 1.0, "d0": NaN, "T": 1.0}}', "non-finite"),
    ("[1, 2]", "saved for vehicle None"),
    ("not json", "JSONDecodeError"),
])
def test_unusable_files_are_refused_with_the_reason(tmp_path, content, match):
    path = tmp_path / "est.json"
    path.write_text(content)
    with pytest.raises(store.StoreError, match=match):
        store.load(str(path), "rov_surge", NAMES)


def test_a_missing_file_is_file_not_found(tmp_path):
    with pytest.raises(FileNotFoundError):
        store.load(str(tmp_path / "none.json"), "rov_surge", NAMES)


def test_learning_state_round_trip_and_a_file_without_it(tmp_path):
    path = tmp_path / "est.json"
    store.save(str(path), "nomoto_ship", ["m", "d", "T"], [4.0, 1.0, 1.0], 7,
               learning={"adaptation_time_s": 123.4, "log_T_variance": [2.5e-4]})
    assert store.load_learning(str(path), "nomoto_ship") == {"adaptation_time_s": 123.4, "log_T_variance": [2.5e-4]}
    store.save(str(path), "nomoto_ship", ["m", "d", "T"], [4.0, 1.0, 1.0], 7)
    assert store.load_learning(str(path), "nomoto_ship") == {}
    with pytest.raises(FileNotFoundError):
        store.load_learning(str(tmp_path / "none.json"), "nomoto_ship")


@pytest.mark.parametrize("learning, match", [
    ('{"adaptation_time_s": -1}', "adaptation_time_s must be finite and >= 0"),
    ('{"adaptation_time_s": NaN}', "adaptation_time_s must be finite"),
    ('{"log_T_variance": [0.0]}', "log_T_variance must be finite and > 0"),
    ('{"log_T_variance": "x"}', "ValueError"),
    ("[1]", "learning: expected an object"),
])
def test_a_bad_learning_state_is_refused_with_the_reason(tmp_path, learning, match):
    path = tmp_path / "est.json"
    path.write_text('{"vehicle": "rov_surge", "estimates": {"m": 1, "d0": 1, "T": 1}, "steps": 1, '
                    f'"learning": {learning}}}')
    assert store.load(str(path), "rov_surge", NAMES) == [1.0, 1.0, 1.0]     # the estimates stay usable
    with pytest.raises(store.StoreError, match=match):
        store.load_learning(str(path), "rov_surge")
