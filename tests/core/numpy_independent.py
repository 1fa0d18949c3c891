"""The tests of tests/core that run once (the numpy-2 runs): numpy-independent ones, and heavy guards whose
every line core-np1 runs in other tests.

tests/core runs twice, on numpy 1.26 (Blender's, run ``core-np1``) and on numpy 2.x (run
``core-np2``). A test listed here reads source code, checks pure-Python validation or plumbing,
or compares two orchestrations of the same computation under the same numpy; core-np1
(``CARDIOMAP_CORE_REPEAT=1``) deselects it, core-np2 runs it. Everything that computes,
reads or writes arrays, or quotes a number in a message (numpy 2 changed the repr of its
scalars) runs on both and is not listed.

``{file: None}``: every test of the file; ``{file: {names}}``: those test functions (all their
parameters). tests/core/test_test_suite.py checks that every name here still exists.

:data:`COVERED_IN_REPEAT` lists the second kind: numerical, but heavy, and with no line of core
that the rest of core-np1 does not also run on numpy 1.26 (tools/repeat_coverage.py measures
it; rerun it when a listed test or the code under it changes).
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


# Heavy real-heart guards and sweeps whose every line of core the rest of core-np1 runs too
# (measured with coverage contexts, tools/repeat_coverage.py: 0 lines of core lost on numpy 1.26),
# so core-np1 leaves them out; core-np2 runs them. ``name[id]`` lists one parameter set only.
# The biv-me base-region cases stay in core-np1: they alone turn an opening's SVD normal
# (core/frame/openings.py), whose sign is up to LAPACK; so does test_surface_fuzz, the only
# test to reach five repair branches (tools/repeat_coverage.py, 2026-12-21).
COVERED_IN_REPEAT = {
    "test_base_region.py": {"test_real_base_region_is_clean[Cobiveco LV]",
                            "test_real_base_region_is_clean[Cobiveco RV]",
                            "test_real_base_region_is_clean[prepared dirty LV]"},
    "test_memory.py": {"test_memory_estimate_within_20_percent_of_measured_peak"},
    "test_progress.py": {"test_progress_is_frequent_and_cancel_is_prompt",
                         "test_landmark_sensitivity_progress_and_cancel",
                         "test_chunked_maps_with_a_warped_rim_give_the_same_numbers",
                         "test_chunked_maps_are_bit_identical"},
    "test_cohort.py": {"test_partner_rows_give_automatic_landmarks_on_a_real_heart",
                       "test_failing_hearts_are_logged_and_the_batch_goes_on"},
    "test_fast_paths.py": {"test_inside_grid_equals_ray_parity",
                           "test_maybe_within_never_rules_out_a_point_within_tol",
                           "test_inside_grid_farther_than_is_a_proof"},
    "test_frame.py": {"test_real_lv_surface"},
    "test_frame_refusals.py": {"test_a_voxel_too_coarse_for_h_gets_advice_that_works"},
}


def is_numpy_independent(filename, function):
    """Whether the test ``function`` (its name without parameters) of ``filename`` is listed."""
    names = NUMPY_INDEPENDENT.get(filename, ())
    return names is None or function in names


def is_covered_in_repeat(filename, function, name):
    """Whether the test ``function`` of ``filename``, or this parameter set of it (``name``, the
    test's name with its parameter id), is listed in :data:`COVERED_IN_REPEAT`."""
    names = COVERED_IN_REPEAT.get(filename, ())
    return names is None or function in names or name in names
