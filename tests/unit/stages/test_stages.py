"""Model stages (``model: {kind: identify | identify_crpi}``): one registry, one interface.

The spec, its sizing, ``validate``, the runner and ``identify SPEC`` reach a stage through
:data:`hystctl.stages.STAGES` (:class:`hystctl.stages.base.ModelStage`), never by its kind; the
spec's ``model:`` union must list exactly the registered stages; a stage writes its files all
or none.
"""

from __future__ import annotations

import typing
from pathlib import Path

import pytest

from hystctl.stages import STAGES
from hystctl.stages.base import ModelStage

ROOT = Path(__file__).resolve().parents[3]


def _literal_kind(cls) -> str:
    (kind,) = typing.get_args(cls.model_fields["kind"].annotation)
    return kind


@pytest.mark.parametrize("kind", STAGES.kinds())
def test_a_stage_carries_its_spec_and_the_spec_model_union_is_built_from_it(kind):
    # the stage object is the one place a stage is listed: its spec class says its kind,
    # and the spec's model: union and kind list take it from the registry
    from hystctl.spec.checks import KINDS
    from hystctl.spec.schema import ModelSourceSpec

    cls = STAGES.cls(kind).spec
    assert _literal_kind(cls) == kind
    union, _ = typing.get_args(ModelSourceSpec)  # Annotated[Union[...], discriminator]
    assert cls in typing.get_args(union)
    assert kind in KINDS[("model",)]


@pytest.mark.parametrize("kind", STAGES.kinds())
def test_every_stage_is_a_model_stage_writing_model_yaml_last(kind):
    stage = STAGES.get(kind)
    assert isinstance(stage, ModelStage) and stage.kind == kind
    assert stage.files[-1] == "model.yaml" and len(set(stage.files)) == len(stage.files)


def test_identify_spec_refuses_a_spec_without_a_stage_naming_the_stages(tmp_path):
    from hystctl.engine.track import identify_spec
    from hystctl.errors import SpecError

    spec = tmp_path / "s.yaml"
    spec.write_text("experiment: x\nplant: {kind: dea_twin}\ndt: 0.001\n"
                    "drive: {kind: sine, amplitude: 0.5, offset: 2.0, frequency: 1.0}\n"
                    "cycles: 1\n")
    with pytest.raises(SpecError) as err:
        identify_spec(spec, out=tmp_path / "out")
    assert "no identification stage" in err.value.message
    assert ", ".join(STAGES.kinds()) in err.value.message
    assert not (tmp_path / "out").exists()


def test_the_crpi_stage_writes_all_its_files_or_none(tmp_path, monkeypatch):
    """A write that fails at the fourth file leaves no file and no temporary one."""
    from hystctl import safeio
    from hystctl.safeio import OutputError
    from hystctl.spec.load import load_spec
    from hystctl.stages.crpi import FILES

    loaded = load_spec(ROOT / "experiments" / "piezo" / "identify.yaml")
    stage = STAGES.get("identify_crpi")
    real = safeio.atomic_open
    opened = []

    def failing(path, *args, **kwargs):
        opened.append(Path(path).name)
        if len(opened) == 4:
            raise OSError(28, "No space left on device")
        return real(path, *args, **kwargs)

    monkeypatch.setattr(safeio, "atomic_open", failing)
    out = tmp_path / "ident"
    with pytest.raises(OutputError, match="no space left"):
        stage.run(loaded, out=out)
    assert opened == list(reversed(FILES))[:4]
    assert sorted(p.name for p in out.iterdir()) == []

    monkeypatch.setattr(safeio, "atomic_open", real)
    result = stage.run(loaded, out=out)
    assert sorted(p.name for p in out.iterdir()) == sorted(FILES)
    assert result.model_.kind == "crpi"
