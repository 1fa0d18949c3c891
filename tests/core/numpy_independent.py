"""The tests of tests/core whose outcome cannot depend on numpy's version: run once (core-np2).

tests/core runs twice, on numpy 1.26 (Blender's, run ``core-np1``) and on numpy 2.x (run
``core-np2``). A test listed here reads source code, checks pure-Python validation or plumbing,
or compares two orchestrations of the same computation under the same numpy; core-np1
(``CARDIOMAP_CORE_REPEAT=1``) deselects it, core-np2 runs it. Everything that computes,
reads or writes arrays, or quotes a number in a message (numpy 2 changed the repr of its
scalars) runs on both and is not listed.

``{file: None}``: every test of the file; ``{file: {names}}``: those test functions (all their
parameters). tests/core/test_test_suite.py checks that every name here still exists.
"""

NUMPY_INDEPENDENT = {
    # this list and the profiles themselves
    "test_test_suite.py": None,
    # AST scans of core/ and the add-on (imports, ranks, public names, lengths, docstrings)
    "test_architecture.py": None,
    # docs/reference.md and the README's troubleshooting against constants and the add-on's source
    "test_reference_docs.py": None,
    # a text scan of core/ (importing every module stays on both: an import can use numpy)
    "test_no_blender_imports.py": {"test_no_blender_import_statement_in_core"},
    # plain Python: defaults are the constants, the dict form round-trips through JSON
    "test_settings.py": {"test_defaults_come_from_constants", "test_dict_round_trip"},
    # threads calling threads: no array in it
    "test_fast_paths.py": {"test_nested_thread_work_runs_serially_in_the_pool"},
    # the cohort's orchestration: manifest parsing, scheduler choice, resume after a kill,
    # Dask = process pool. The compared results are computed under the same numpy in both
    # arms; the results themselves (test_clean_run_outputs, the atlas, the synthetic cohort,
    # failing hearts) run on both numpy versions.
    "test_cohort.py": {
        "test_manifest_errors_name_line_and_fix",
        "test_manifest_paths_relative_extra_columns_and_partner",
        "test_rerun_skips_unchanged_and_remaps_changed",
        "test_kill_mid_run_then_rerun_equals_clean_run",
        "test_local_cluster_equals_process_pool",
        "test_remote_scheduler_address_equals_process_pool",
        "test_local_cluster_workers_keep_glibc_default_trimming",
        "test_scheduler_errors",
        "test_atlas_refuses_an_unfinished_run",
    },
}


def is_numpy_independent(filename, function):
    """Whether the test ``function`` (its name without parameters) of ``filename`` is listed."""
    names = NUMPY_INDEPENDENT.get(filename, ())
    return names is None or function in names
