vibro_test_exe(test_cg test_cg.c)
target_link_libraries(test_cg PRIVATE vb_cg)
vibro_add_cases(test_cg unit collision_rule prediction_drag engine_pair_with_drag isolated_travel sync_rule
                elastic_conservation_cells elastic_conservation_nlist enskog_rate neighbour_modes_agree dense_cluster
                absorbing_fast_forward same_seed snapshot_resume tc_model validation closed_forms memory_budget
                calendar_width_independent lazy_rebase lattice_small_n reference_sequence)
