/*  Tests of kb_ctx.pl: the evaluation context.
*/
:- use_module(library(plunit)).
:- use_module(kb_ctx).

:- begin_tests(kb_ctx).

test(a_new_context_is_strict_and_knows_no_solution) :-
    new_ctx(now, 5.0, cover(5.0, 5.0), false, C),
    ctx_view(C, V), ctx_now(C, N), ctx_scope(C, S),
    assertion(V-N-S == now-5.0-cover(5.0, 5.0)),
    assertion(\+ found(C)),
    assertion(\+ ctx_tolerant(C)),
    assertion(\+ ctx_explaining(C)).
test(found_is_shared_by_derived_contexts_but_not_by_fresh_ones) :-
    new_ctx(now, 5.0, any, true, C),
    with_scope(C, cover(1.0, 2.0), C1),
    tolerant(C1, [], C2),
    fresh(C, F),
    set_found(C2),
    assertion(found(C)),
    assertion(found(C1)),
    assertion(\+ found(F)),
    assertion(ctx_tolerant(C2)),
    assertion(ctx_explaining(C)).
test(explain_true_reads_the_decisive_atoms_and_all_every_one) :-
    new_ctx(now, 5.0, any, true, T),
    new_ctx(now, 5.0, any, all, A),
    new_ctx(now, 5.0, any, false, F),
    assertion(( ctx_explaining(T), ctx_explaining_decisive(T) )),
    assertion(( ctx_explaining(A), \+ ctx_explaining_decisive(A) )),
    assertion(( \+ ctx_explaining(F), \+ ctx_explaining_decisive(F) )).
test(set_found_survives_backtracking) :-
    new_ctx(now, 5.0, any, false, C),
    (   set_found(C), fail ; true ),
    assertion(found(C)).
test(wanting_true_knows_a_solution) :-
    new_ctx(now, 5.0, any, false, C),
    wanting_true(C, W),
    assertion(found(W)),
    assertion(\+ found(C)).
test(the_key_leaves_out_now_and_explain) :-
    new_ctx(now, 5.0, any, false, C1),
    new_ctx(now, 6.0, any, true, C2),
    ctx_key(C1, item, K1),
    ctx_key(C2, item, K2),
    assertion(K1 == K2),
    with_scope(C1, cover(0.0, 1.0), C3),
    ctx_key(C3, item, K3),
    assertion(K1 \== K3).
test(tolerant_contexts_collect_the_unbound_variables_as_open) :-
    new_ctx(now, 5.0, any, false, C),
    ctx_open(C, O0),
    assertion(O0 == []),
    tolerant(C, f(X, a, Y), C1),
    ctx_open(C1, O1),
    assertion(O1 == [X, Y]),
    tolerant(C1, g(Z, X), C2),
    ctx_open(C2, O2),
    assertion(O2 == [Z, X, Y]),
    ctx_key(C1, item, K1),
    ctx_key(C2, item, K2),
    assertion(K1 == K2).
test(universal_interval) :-
    universal(S-U),
    assertion(S =:= 0), assertion(U =:= inf).

:- end_tests(kb_ctx).
