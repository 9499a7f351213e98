/*  Tests of kb_term_world.pl: the world state of a run, and conflicts
    between a rule concluding a verification predicate true and one
    concluding it false.
*/
:- use_module(library(plunit)).
:- use_module(kb_api).
:- use_module(kb_syntax, [op(_, _, _)]).

:- begin_tests(kb_term_world).

:- include('kb_testing.plt').

%  Two runs, each with its own state; an action nested two deep in the
%  first; an action of no run.

runs :-
    fresh,
    tell("[triple(e1, tracebot:hasWorldState, s1), triple(e2, tracebot:hasWorldState, s2), has_subevent(e1, p1), has_subevent(p1, a1), has_subevent(e2, a2)]").

test(an_action_reads_its_runs_state) :-
    runs,
    iri(s1, S1), iri(s2, S2),
    ask("world_state(a1, S)", true, [['S'=S1]]),
    ask("world_state(a2, S)", true, [['S'=S2]]),
    ask("world_state(e1, S)", true, [['S'=S1]]).
test(an_action_of_no_run_reads_the_current_state) :-
    runs,
    iri(tracebot:'CurrentState', Current),
    ask("world_state(other, S)", true, [['S'=Current]]).
test(the_state_is_explained_by_the_links) :-
    runs,
    explained("world_state(a1, _)", true, Because),
    length(Because, 3).

%  A rule that reads the fluents of the action's run through worldState.

test(a_rule_reads_the_fluents_of_the_actions_run) :-
    runs,
    tell("[triple(s1, tracebot:has_fluent, f1), triple(f1, tracebot:ok, 'true'^^xsd:boolean), triple(s2, tracebot:has_fluent, f2), triple(f2, tracebot:ok, 'false'^^xsd:boolean), closed(triple(s2, tracebot:has_fluent, _)), triple(tracebot:'CurrentState', tracebot:has_fluent, f3), triple(f3, tracebot:ok, 'true'^^xsd:boolean)]"),
    load([ rule("Feasible:Ok",
                triple(A, tracebot:is_feasible, true^^xsd:boolean),
                [ builtin(worldState, [S, A]),
                  triple(S, tracebot:has_fluent, F),
                  triple(F, tracebot:ok, true^^xsd:boolean) ]) ]),
    tell("[has_type(tracebot:ok, owl:'DatatypeProperty'), has_type(tracebot:ok, owl:'FunctionalProperty')]"),
    ask("is_feasible(a1)", true),
    ask("is_feasible(a2)", false),
    ask("is_feasible(loose)", true).

%  A grasp whose verifier says it succeeded while a postcondition rule
%  says it failed.

grasp_rules :-
    fresh,
    tell("[has_type(tracebot:is_successful, owl:'DatatypeProperty')]"),
    load([ rule("Success:Verified",
                triple(A, tracebot:is_successful, true^^xsd:boolean),
                [ triple(A, tracebot:verdict, true^^xsd:boolean) ]),
           rule("Postcondition:Failed",
                triple(A, tracebot:is_successful, false^^xsd:boolean),
                [ triple(A, tracebot:grasped, false^^xsd:boolean) ]) ]),
    tell("[triple(g1, tracebot:verdict, 'true'^^xsd:boolean), triple(g2, tracebot:grasped, 'false'^^xsd:boolean), triple(g3, tracebot:verdict, 'true'^^xsd:boolean), triple(g3, tracebot:grasped, 'false'^^xsd:boolean)]").

test(a_rule_concluding_false_makes_it_false) :-
    grasp_rules,
    ask("is_successful(g1)", true),
    ask("is_successful(g2)", false),
    ask("postcondition_conflict(g1, _, _)", false).
test(a_true_and_a_false_conclusion_are_a_conflict) :-
    grasp_rules,
    ask("is_successful(g3)", unknown),
    explained("is_successful(g3)", unknown, Because),
    assertion(( member(Item, Because), get_dict(conflict, Item, _),
                get_dict(for, Item, "Success:Verified"), get_dict(against, Item, "Postcondition:Failed") )),
    iri(g3, G3),
    ask("postcondition_conflict(A, F, G)", true, [['A'=G3, 'F'="Success:Verified", 'G'="Postcondition:Failed"]]).

:- end_tests(kb_term_world).
