"""The JSON Schema accepts every shipped file and rejects bad ones."""

import copy
import json

import jsonschema
import pytest

import rendezvous


@pytest.fixture(scope="module")
def validator():
    schema = rendezvous.schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


#: Model folders and the schema definition their files follow.
MODELS = {"dynamics": "DynamicsModel", "target": "TargetModel",
          "network": "NetworkModel", "disturbance": "Disturbance"}


def test_every_shipped_file_validates(root, validator):
    experiments = sorted((root / "experiments").rglob("*.json"))
    assert len(experiments) > 15
    for f in experiments:
        errors = list(validator.iter_errors(json.loads(f.read_text())))
        assert not errors, (f, [e.message for e in errors])
    schema = rendezvous.schema()
    for folder, name in MODELS.items():
        model = jsonschema.Draft202012Validator(
            {"$schema": schema["$schema"], "$ref": f"#/$defs/{name}", "$defs": schema["$defs"]})
        files = [f for f in sorted((root / "models" / folder).glob("*.json"))]
        assert files, folder
        for f in files:
            errors = list(model.iter_errors(json.loads(f.read_text())))
            assert not errors, (f, [e.message for e in errors])


def test_unknown_fields_and_wrong_types_are_rejected(root, validator):
    doc = json.loads((root / "experiments/thesis-3.1.1.json").read_text())
    validator.validate(doc)
    unknown = copy.deepcopy(doc)
    unknown["protocol"]["tff"] = 1
    assert not validator.is_valid(unknown)
    wrong = copy.deepcopy(doc)
    wrong["runs"] = "many"
    assert not validator.is_valid(wrong)
    bad_model = copy.deepcopy(doc)
    bad_model["network"] = {"topology": "central-unit",
                            "delay": {"model": "folded-normal", "mu": 0}}
    assert not validator.is_valid(bad_model), "folded-normal without sigma"
    bad_variant = copy.deepcopy(doc)
    bad_variant["protocol"]["delayed"] = {"late": "keep"}
    assert not validator.is_valid(bad_variant)
    committed = json.loads((root / "schema/experiment.schema.json").read_text())
    assert committed == rendezvous.schema()


def test_schema_keys_are_accepted(root, validator):
    doc = json.loads((root / "experiments/thesis-3.1.1.json").read_text())
    doc["$schema"] = "../schema/experiment.schema.json"
    validator.validate(doc)
    net = json.loads((root / "models/network/perfect.json").read_text())
    net["$schema"] = "experiment.schema.json#/$defs/NetworkModel"
    schema = rendezvous.schema()
    jsonschema.Draft202012Validator(
        {"$schema": schema["$schema"], "$ref": "#/$defs/NetworkModel", "$defs": schema["$defs"]}
    ).validate(net)
