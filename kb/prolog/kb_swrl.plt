/*  Tests of kb_swrl.pl: rules evaluated backward.
*/
:- use_module(library(plunit)).
:- use_module(kb_api).

:- begin_tests(kb_swrl).

:- include('kb_testing.plt').

%  Reachability over `next`, a recursive rule, on a cycle a -> b -> c -> a.

reach :-
    fresh,
    load([ rule("Reach:base", triple(X, tracebot:reaches, Y), [triple(X, tracebot:next, Y)]),
           rule("Reach:step", triple(X, tracebot:reaches, Z),
                [triple(X, tracebot:next, Y), triple(Y, tracebot:reaches, Z)]) ]),
    tell("[triple(a, tracebot:next, b), triple(b, tracebot:next, c), triple(c, tracebot:next, a)]").

test(a_rule_head_is_derived) :-
    reach,
    ask("triple(a, tracebot:reaches, b)", true),
    ask("holds(a, tracebot:reaches, b)", true).
test(an_ask_of_no_solutions_leaves_no_derivation_open) :-
    % limit 0: the truth alone; what its evaluation marked as being derived must not stay
    % marked for the next ask of this process
    reach,
    kb_syntax:read_query("holds(a, tracebot:reaches, b)", Query, Bindings),
    get_time(Now),
    once(kb_api:memoised(kb_api:ask(Query, Bindings, 0, none, Now, false, Reply))),
    assertion(Reply.truth == "true"),
    ask("holds(a, tracebot:reaches, b)", true).
test(recursive_rules_terminate_on_cycles) :-
    reach,
    ask("triple(a, tracebot:reaches, c)", true),
    ask("triple(a, tracebot:reaches, d)", unknown),
    values("triple(a, tracebot:reaches, X)", 'X', Xs0),
    sort(Xs0, Xs),
    maplist(iri, [a, b, c], Expected),
    assertion(Xs == Expected).
test(recursive_rules_enumerate_the_closure_of_a_cycle) :-
    reach,
    values("triple(a, tracebot:reaches, X)", 'X', Xs),
    maplist(iri, [a, b, c], ABC),
    assertion(Xs == ABC),
    values("triple(X, tracebot:reaches, a)", 'X', Ys),
    assertion(Ys == ABC),
    ask("triple(X, tracebot:reaches, Y)", true, Solutions),
    findall(S-O, ( member(Sol, Solutions), memberchk('X'=S, Sol), memberchk('Y'=O, Sol) ), Pairs0),
    sort(Pairs0, Pairs),
    findall(S-O, ( member(S, ABC), member(O, ABC) ), All),
    assertion(Pairs == All),
    values("holds(X, tracebot:reaches, c)", 'X', Zs),
    assertion(Zs == ABC).
test(a_retraction_changes_what_rules_derive) :-
    reach,
    untell("triple(b, tracebot:next, c)"),
    ask("triple(a, tracebot:reaches, c)", unknown).
test(explanation_names_the_rule) :-
    reach,
    explained("triple(a, tracebot:reaches, b)", true, Because),
    assertion(( member(Item, Because), get_dict(rule, Item, "Reach:base") )).
test(an_unknown_body_explains_an_unknown_head) :-
    reach,
    explained("triple(x, tracebot:reaches, y)", unknown, Because),
    assertion(( member(Item, Because), get_dict(rule, Item, _), get_dict(missing, Item, _) )).

%  Class rules: a rule for a sub-class counts for the class.

test(a_rule_for_a_sub_class_counts) :-
    fresh,
    tell("triple(tracebot:'Grasp', rdfs:subClassOf, dul:'Action')"),
    load([ rule("Grasp", triple(X, rdf:type, tracebot:'Grasp'),
                [triple(X, tracebot:usesGripper, _)]) ]),
    tell("triple(a1, tracebot:usesGripper, g1)"),
    ask("has_type(a1, tracebot:'Grasp')", true),
    ask("is_action(a1)", true),
    ask("is_action(a2)", unknown).

%  Rule bodies read holds/3: a told inverse satisfies a body atom.

test(rule_bodies_see_owl_entailment) :-
    fresh,
    tell("[triple(tracebot:verifies, owl:inverseOf, tracebot:isVerifiedBy), triple(v1, tracebot:verifies, a1), triple(v1, tracebot:result, ok)]"),
    load([ rule("Ok", triple(A, tracebot:ok, yes),
                [triple(A, tracebot:isVerifiedBy, V), triple(V, tracebot:result, ok)]) ]),
    ask("triple(a1, tracebot:ok, yes)", true).

%  Built-ins in bodies: computing and comparing.

test(builtins_in_rule_bodies) :-
    fresh,
    load([ rule("Heavy", triple(X, rdf:type, tracebot:'Heavy'),
                [triple(X, tracebot:grams, G), builtin(divide, [K, G, 1000]),
                 builtin(greaterThan, [K, 1])]) ]),
    tell("[triple(b1, tracebot:grams, 1500), triple(b2, tracebot:grams, 500)]"),
    ask("has_type(b1, tracebot:'Heavy')", true),
    ask("has_type(b2, tracebot:'Heavy')", unknown),
    ask("has_type(b3, tracebot:'Heavy')", unknown).

%  The body is planned from what the head binds: with the subject known
%  the walk starts from it, with the object known from that.

test(body_plan_follows_the_bound_arguments) :-
    reach,
    ask("triple(b, tracebot:reaches, a)", true),
    values("triple(X, tracebot:reaches, a)", 'X', Xs),
    iri(c, C),
    assertion(memberchk(C, Xs)).

:- end_tests(kb_swrl).
