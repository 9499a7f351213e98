/*  Tests of kb_memo.pl: caches, memos and nested derivations.
*/
:- use_module(library(plunit)).
:- use_module(kb_api).
:- use_module(kb_memo).

:- begin_tests(kb_memo).

:- include('kb_testing.plt').

%  A goal local to this unit: the meta-predicates, imported (through
%  user) and called unqualified as the evaluator calls them, must run it
%  in this module.

counted(V) :-
    flag(kb_memo_test, N, N + 1),
    V is N + 1.

calls(N) :-
    get_flag(kb_memo_test, N).

reset_calls :-
    set_flag(kb_memo_test, 0).

test(cached_runs_the_goal_in_the_caller_module) :-
    fresh, reset_calls,
    cached(k1, test, now, V1, counted(V1)),
    cached(k1, test, now, V2, counted(V2)),
    assertion(V1 == 1), assertion(V2 == 1),
    calls(N), assertion(N == 1).
test(cached_is_per_terminology_generation) :-
    fresh, reset_calls,
    cached(k2, test, now, V1, counted(V1)),
    tell("triple(a, rdfs:subClassOf, b)"),
    cached(k2, test, now, V2, counted(V2)),
    assertion(V1 == 1), assertion(V2 == 2).
test(cached_computes_afresh_for_a_past_view) :-
    fresh, reset_calls,
    cached(k3, test, at(5), V1, counted(V1)),
    cached(k3, test, at(5), V2, counted(V2)),
    assertion(V1 == 1), assertion(V2 == 2).
test(nested_refuses_a_cycle_and_counts_it) :-
    get_flag(kb_cut_derivations, Cuts0),
    assertion(nested(a-p-b, true)),
    assertion(\+ nested(X-p-b, nested(Y-p-b, true))),
    assertion(nested(a-p-b, nested(b-p-c, true))),
    get_flag(kb_cut_derivations, Cuts),
    assertion(Cuts =:= Cuts0 + 1),
    assertion(var(X)), assertion(var(Y)).
test(nested_stops_at_eight_open_derivations) :-
    assertion(deep(8)),
    assertion(\+ deep(9)).
test(deriving_only_inside_nested) :-
    assertion(\+ deriving),
    assertion(nested(a, deriving)).
test(memo_remembers_for_one_ask) :-
    fresh, reset_calls,
    kb_ctx:new_ctx(now, 0.0, any, false, C),
    memoised(( memo(item, C, V, counted(V), R1),
                       memo(item, C, V, counted(V), R2) )),
    assertion(R1 == 1), assertion(R2 == 1),
    memoised(memo(item, C, V3, counted(V3), R3)),
    assertion(R3 == 2).
test(memo_outside_an_ask_just_runs) :-
    fresh, reset_calls,
    kb_ctx:new_ctx(now, 0.0, any, false, C),
    memo(item, C, V1, counted(V1), R1),
    memo(item, C, V2, counted(V2), R2),
    assertion(R1 == 1), assertion(R2 == 2).
test(remembered_only_while_deriving) :-
    fresh, reset_calls,
    kb_ctx:new_ctx(now, 0.0, any, false, C),
    memoised(( remembered(a, C, V1, counted(V1), _),
                       remembered(a, C, V2, counted(V2), _),
                       calls(Top),
                       nested(x, ( remembered(a, C, V3, counted(V3), _),
                                           remembered(a, C, V4, counted(V4), _) )) )),
    assertion(Top == 2),
    calls(N), assertion(N == 3).

deep(0) :- !.
deep(N) :-
    N1 is N - 1,
    nested(level(N), deep(N1)).

:- end_tests(kb_memo).
