"""``motovg reproduce``: every figure study (:mod:`motovg_jax.app.figure_studies`), then
the comparison table (:mod:`motovg_jax.app.summary`), into one folder."""

from .figure_studies import QUICK, STUDIES, _paths, run_root_loci
from .summary import summary_rows, write_summary


def reproduce(out_dir, studies=None, progress=True, skip=(), quick=False, actuator_path=None):
    """Run every available figure study (less ``skip``) into ``out_dir`` and write
    ``summary.md/json``; with ``studies`` given, run only those and return their results.
    ``quick``: small grids and few optimiser steps (:data:`QUICK`) for a first look.
    ``actuator_path``: the path of the figures and the design studies (default the models'
    default); the root loci and the forced runs are also computed on the other path, and
    every controlled-machine row reports both."""
    from tqdm.auto import tqdm

    names = [n for n in STUDIES if n not in skip] if studies is None else list(studies)
    bad = sorted((set(names) | set(skip)) - set(STUDIES))
    if bad:
        raise ValueError(f"`studies` and `skip` must be subsets of {sorted(STUDIES)}, got {bad}")
    main, _ = _paths(actuator_path)
    res = {}
    for n in tqdm(names, desc="motovg reproduce" + (" --quick" if quick else ""),
                  disable=not progress):
        if n == "root_loci":
            res.update(run_root_loci(out_dir, n_speeds=QUICK["n_speeds"] if quick else 69,
                                     actuator_path=main))
        elif n in ("forced", "design"):
            res.update(STUDIES[n](out_dir, actuator_path=main,
                                  **({"quick": True} if quick and n == "design" else {})))
        else:
            res.update(STUDIES[n](out_dir))
    if studies is None:
        rows = summary_rows(res)
        for r in rows:  # the path every row's 'ours' was computed on
            r.setdefault("actuator_path", main)
        return write_summary(out_dir, rows, quick=quick)
    return res
