/*  Tests of kb_whitelist.pl: what a query may call, and the refusals.
*/
:- use_module(library(plunit)).
:- use_module(kb_api).
:- use_module(kb_syntax, [op(_, _, _)]).

:- begin_tests(kb_whitelist).

:- include('kb_testing.plt').

refused(Goal, Formal) :-
    catch(( kb_whitelist:check_goal(Goal), Formal = none ), error(Formal, _), true).

test(forbidden_predicates_are_unknown_procedures) :-
    forall(member(G-PI, [ shell(ls)-shell/1, halt-halt/0, assertz(x)-assertz/1,
                          open(f, read, _)-open/3, consult(f)-consult/1,
                          retract(x)-retract/1, nb_setval(k, v)-nb_setval/2 ]),
           ( refused(G, E),
             assertion(E == existence_error(procedure, PI)) )).
test(a_forbidden_goal_anywhere_is_refused) :-
    refused((triple(a, b, c) ; \+ (true, shell(ls))), E1),
    assertion(E1 == existence_error(procedure, shell/1)),
    refused(findall(X, (member(X, [1]), halt), _), E2),
    assertion(E2 == existence_error(procedure, halt/0)),
    refused(triple(a, b, c) during [0, 1] , none),
    refused(shell(ls) during [0, 1], E3),
    assertion(E3 == existence_error(procedure, shell/1)),
    refused(forall(true, shell(x)) since 5, E4),
    assertion(E4 == existence_error(procedure, shell/1)).
test(module_qualified_goals_are_refused) :-
    refused(lists:append(_, _, _), E1),
    assertion(E1 == existence_error(procedure, lists:append/3)),
    refused(kb_eval:eval(a, b, c), E2),
    assertion(E2 == existence_error(procedure, kb_eval:eval/3)).
test(a_non_callable_goal_is_a_type_error) :-
    refused((true, 42), E),
    assertion(E == type_error(callable, 42)).
test(allowed_goals_pass) :-
    forall(member(G, [ triple(_, _, _), holds(_, _, _), is_action(_), occurs(_),
                       interval_before(_, _), subclass_of(_, _), is_feasible(_),
                       builtin(add, [_, 1, 2]), rdf_list(_, _), new_iri(_),
                       member(_, [1]), atom_length(abc, _), _ is 1 + 2,
                       (true -> fail ; true), naf(fail), limit(1, true),
                       call(triple, _, _, _), [triple(_, _, _), true] ]),
           assertion(refused(G, none))).
test(variables_are_checked_when_bound) :-
    refused(call(_), none),
    fresh,
    refusal("G = shell(ls), call(G)", Type),
    assertion(Type == existence_error),
    refusal("call(assertz, x)", Type2),
    assertion(Type2 == existence_error).
test(refusal_comes_before_anything_runs) :-
    fresh,
    refusal("kb_project(triple(a, b, c)), triple(a, b, c)", _),
    ask("triple(a, b, c)", unknown).
test(safe_builtins_are_closed_world) :-
    fresh,
    ask("member(X, [1, 2]), X > 1", true),
    ask("atom_length(abc, 4)", false),
    ask("X = f(X)", false).

:- end_tests(kb_whitelist).
