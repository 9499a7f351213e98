/*  Tests of kb_term_verification.pl: the verification predicates and
    the completion of defined heads.
*/
:- use_module(library(plunit)).
:- use_module(kb_api).
:- use_module(kb_syntax, [op(_, _, _)]).

:- begin_tests(kb_term_verification).

:- include('kb_testing.plt').

%  A grasp is feasible when its gripper works.  Grasp and Lift are
%  disjoint; `works` is a functional boolean data property, and each
%  grasp's grippers are told closed, as the rule base tells its links.

grasps :-
    fresh,
    tell("[has_type(tracebot:works, owl:'DatatypeProperty'), has_type(tracebot:works, owl:'FunctionalProperty'), has_type(tracebot:is_feasible, owl:'DatatypeProperty'), triple(tracebot:'Grasp', owl:disjointWith, tracebot:'Lift')]"),
    load([ rule("Feasible:Grasp",
                triple(A, tracebot:is_feasible, true^^xsd:boolean),
                [ has_type(A, tracebot:'Grasp'),
                  triple(A, tracebot:hasGripper, G),
                  triple(G, tracebot:works, true^^xsd:boolean) ]) ]),
    tell("[has_type(a1, tracebot:'Grasp'), triple(a1, tracebot:hasGripper, g1), triple(g1, tracebot:works, true)]"),
    tell("[has_type(a2, tracebot:'Grasp'), triple(a2, tracebot:hasGripper, g2)]"),
    tell("[has_type(a3, tracebot:'Grasp'), triple(a3, tracebot:hasGripper, g3), triple(g3, tracebot:works, false)]"),
    tell("[closed(triple(a1, tracebot:hasGripper, _)), closed(triple(a2, tracebot:hasGripper, _)), closed(triple(a3, tracebot:hasGripper, _))]"),
    tell("has_type(a4, tracebot:'Lift')").

test(a_true_body_makes_it_true) :-
    grasps,
    ask("is_feasible(a1)", true).
test(an_undecided_body_leaves_it_unknown) :-
    grasps,
    ask("is_feasible(a2)", unknown).
test(a_false_body_makes_it_false) :-
    grasps,
    ask("is_feasible(a3)", false).
test(a_disjoint_class_makes_the_body_false) :-
    grasps,
    ask("is_feasible(a4)", false).
test(no_rule_at_all_is_unknown) :-
    grasps,
    ask("is_successful(a1)", unknown),
    ask("is_functional(g1)", unknown).
test(the_triple_form_is_completed_too) :-
    grasps,
    ask("triple(a3, tracebot:is_feasible, true)", false),
    ask("holds(a1, tracebot:is_feasible, true)", true).
test(a_told_verdict_decides) :-
    grasps,
    tell("triple(a2, tracebot:is_feasible, true)"),
    ask("is_feasible(a2)", true),
    tell("triple(a1, tracebot:is_feasible, false)"),
    ask("is_feasible(a1)", false).
test(explanation_of_false_names_the_completion) :-
    grasps,
    explained("is_feasible(a4)", false, Because),
    assertion(( member(Item, Because), get_dict(completed, Item, _) )).
test(explanation_of_unknown_names_the_gap) :-
    grasps,
    explained("is_feasible(a2)", unknown, Because),
    assertion(( member(Item, Because), get_dict(undecided, Item, _) )),
    assertion(( member(Item2, Because), get_dict(rule, Item2, "Feasible:Grasp"),
                get_dict(missing, Item2, _) )).

%  explain: true keeps the decisive atoms, explain: "all" every one: a
%  rule for pours (a class not disjoint with grasps) does not apply to a
%  grasp, so only the full explanation names it.

test(the_focused_explanation_leaves_out_a_rule_that_does_not_apply) :-
    grasps,
    load([ rule("Feasible:Pour",
                triple(A, tracebot:is_feasible, true^^xsd:boolean),
                [ has_type(A, tracebot:'Pour'),
                  triple(A, tracebot:hasBottle, _) ]) ]),
    explained("is_feasible(a2)", unknown, Focused),
    findall(R, ( member(I, Focused), get_dict(rule, I, R) ), Rules),
    assertion(Rules == ["Feasible:Grasp"]),
    ask_reply("is_feasible(a2)", none, all, Reply),
    findall(R, ( member(I, Reply.explanation.because), get_dict(rule, I, R) ), AllRules),
    assertion(memberchk("Feasible:Pour", AllRules)).

%  A class a rule file declares defined is completed; otherwise a false
%  body leaves it unknown (open world).

adults(Defined) :-
    fresh,
    load([ rule("Adult",
                triple(X, rdf:type, tracebot:'Adult'),
                [ triple(X, tracebot:hasAge, Y),
                  builtin(greaterThanOrEqual, [Y, 18]) ]) ]),
    (   Defined == true
    ->  iri(tracebot:'Adult', Adult),
        load([defined(Adult, 1)])
    ;   true
    ),
    tell("[triple(p1, tracebot:hasAge, 20), triple(p2, tracebot:hasAge, 10)]"),
    tell("[closed(triple(p1, tracebot:hasAge, _)), closed(triple(p2, tracebot:hasAge, _))]").

test(defined_class_is_completed) :-
    adults(true),
    ask("has_type(p1, tracebot:'Adult')", true),
    ask("has_type(p2, tracebot:'Adult')", false),
    ask("has_type(p3, tracebot:'Adult')", unknown).
test(open_class_is_not_completed) :-
    adults(false),
    ask("has_type(p1, tracebot:'Adult')", true),
    ask("has_type(p2, tracebot:'Adult')", unknown).

%  A head with more rule bodies than an explanation lists: the one true
%  body after them still makes it true (it was completed false).

many_fluents :-
    fresh,
    tell("[has_type(tracebot:works, owl:'DatatypeProperty'), has_type(tracebot:works, owl:'FunctionalProperty'), has_type(tracebot:is_feasible, owl:'DatatypeProperty')]"),
    load([ rule("Feasible:AnyWorking",
                triple(A, tracebot:is_feasible, true^^xsd:boolean),
                [ triple(A, tracebot:hasGripper, G),
                  triple(G, tracebot:works, true^^xsd:boolean) ]) ]),
    forall(between(1, 60, I),
           ( format(string(T), "[triple(many, tracebot:hasGripper, g~w), triple(g~w, tracebot:works, 'false'^^xsd:boolean)]", [I, I]),
             tell(T) )),
    tell("closed(triple(many, tracebot:hasGripper, _))").

test(a_late_true_body_still_decides) :-
    many_fluents,
    ask("is_feasible(many)", false),
    tell("[triple(many, tracebot:hasGripper, g61), triple(g61, tracebot:works, 'true'^^xsd:boolean)]"),
    ask("is_feasible(many)", true).

:- end_tests(kb_term_verification).
