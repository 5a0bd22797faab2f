"""``serve --workers N`` sizes the worker pool the process is composed with (default 2), and
``serve --hazard-model`` is the model its vehicles are assessed and answered with."""

from __future__ import annotations

from prreach_gcs.api.serving import ServeOptions, _compose
from prreach_gcs.cli import build_parser
from prreach_gcs.service.server import ServiceOptions


def test_serve_has_two_workers_by_default():
    args = build_parser(("serve",)).parse_args(["serve"])
    assert args.workers == 2 == ServeOptions().service.workers
    assert build_parser(("serve",)).parse_args(["serve", "--workers", "3"]).workers == 3


def test_the_service_pool_has_the_workers_asked_for(tmp_path):
    options = ServeOptions(
        urls=("udpin:127.0.0.1:0",),
        http="none",
        db=str(tmp_path / "s.db"),
        service=ServiceOptions(workers=3),
    )
    process = _compose(options, batches=None)
    assert process.service is not None and process.http is None
    process.service.start()
    try:
        assert process.service.work.workers == 3
    finally:
        process.service.stop()
        process.store.dispose()


def test_serve_assesses_and_solves_on_the_hazard_model_asked_for(tmp_path):
    parse = build_parser(("serve",)).parse_args
    assert parse(["serve"]).hazard_model == "city" == ServeOptions().hazard_model
    assert parse(["serve", "--hazard-model", "uniform"]).hazard_model == "uniform"
    options = ServeOptions(urls=("udpin:127.0.0.1:0",), http="none",
                           db=str(tmp_path / "s.db"), hazard_model="uniform")  # fmt: skip
    process = _compose(options, batches=None)
    assert process.service is not None
    process.service.start()
    try:
        assert process.service.config.assessment.hazard_model == "uniform"
    finally:
        process.service.stop()
        process.store.dispose()
