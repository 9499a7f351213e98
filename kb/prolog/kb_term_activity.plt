/*  Tests of kb_term_activity.pl: the activity model and new_iri/1,2.
*/
:- use_module(library(plunit)).
:- use_module(kb_api).

:- begin_tests(kb_term_activity).

:- include('kb_testing.plt').

grasping :-
    fresh,
    tell("[has_type(a1, dul:'Action'), executes_task(a1, t1), has_type(t1, soma:'Grasping'), has_participant(a1, canister_1), action_succeeded(a1)]").

test(model_predicates_read_the_dul_triples) :-
    grasping,
    ask("is_action(a1)", true),
    ask("triple(a1, dul:executesTask, t1)", true),
    ask("executes_task(a1, T), has_participant(a1, canister_1)", true),
    ask("triple(a1, soma:hasExecutionState, soma:'ExecutionState_Succeeded')", true),
    ask("action_succeeded(a1)", true).
test(model_predicates_are_three_valued) :-
    grasping,
    ask("action_failed(a1)", unknown),
    ask("is_action(canister_1)", unknown),
    tell("\\+ action_failed(a1)"),
    ask("action_failed(a1)", false).
test(model_definition_is_the_triple_query) :-
    kb_term_activity:model_definition(executes_task(A, T), Body),
    iri(dul:executesTask, P),
    assertion(Body == triple(A, P, T)).
test(new_iri_mints_in_the_class_namespace) :-
    fresh,
    ask("new_iri(X, soma:'Grasping')", true, [[ 'X'=X ]]),
    iri(soma:'Grasping_', Prefix),
    assertion(sub_atom(X, 0, _, _, Prefix)),
    ask("new_iri(Y)", true, [[ 'Y'=Y ]]),
    iri(tracebot:'Entity_', Entity),
    assertion(sub_atom(Y, 0, _, _, Entity)).
test(new_iri_in_a_projection_is_typed) :-
    fresh,
    tell("[new_iri(A, dul:'Action'), has_participant(A, c1)]"),
    ask("is_action(A), has_participant(A, c1)", true).
test(ask_only_heads_are_not_projectable) :-
    fresh,
    catch(tell("precondition_of(s1, a1)"), error(E, _), true),
    assertion(E = permission_error(project, procedure, precondition_of/2)).
test(precondition_of_follows_the_transition) :-
    fresh,
    tell("[triple(a1, tracebot:has_transition, tr1), triple(tr1, tracebot:from, s1), triple(tr1, tracebot:to, s2)]"),
    ask("precondition_of(s1, a1)", true),
    ask("postcondition_of(s2, a1)", true),
    ask("postcondition_of(s1, a1)", unknown).

:- end_tests(kb_term_activity).
