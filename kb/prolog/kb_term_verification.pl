/*  TraceKB: the verification predicates, and completed (defined) heads.
*/
:- module(kb_term_verification,
          [ completed_atom/4,         % +P, +O0, +Ctx, -O
            eval_completed/5,         % +S, +P, +O, +Ctx, -Result
            conflicting_rules/6       % ?S, +P, +Ctx, -For, -Against, -Support
          ]).
:- use_module(library(lists)).
:- use_module(library(apply)).
:- use_module(library(solution_sequences)).
:- use_module(kb_syntax).
:- use_module(kb_terms, [xsd/2]).
:- use_module(kb_store, [defined_head/2]).
:- use_module(kb_model, [iri/2]).
:- use_module(kb_expand).
:- use_module(kb_ctx, [universal/1, ctx_explaining_decisive/1]).
:- use_module(kb_focus, [decisive_gaps/2]).
:- use_module(kb_facts, [triple_true/5, normalise_object/4]).
:- use_module(kb_owl, [owl_entailed/5]).
:- use_module(kb_refute, [triple_false/6]).
:- use_module(kb_swrl, [derived/6]).
:- use_module(kb_eval, []).

goal_expansion(G0, G) :- kb_goal_expansion(G0, G).

/** <module> Verification: is_feasible/1, is_successful/1, is_functional/1

TraceBot's verification predicates (QUERY_LANGUAGE.md section 2) as a
term file, and the completion of defined heads they rest on (section
6): a defined head is true when a told fact or a rule body says so,
false when refuted or when every rule body for the head is false,
unknown otherwise.  The verification predicates are defined; so is every
head a rule file declares with `defined(Name/Arity)`: a class (arity 1)
or a property (arity 2).  `is_feasible(A)` is the completed atom
`triple(A, tracebot:is_feasible, true)`; triple/3 and holds/3 of a
defined head (kb_term_triple.pl) are completed the same way, through
completed_atom/4 and eval_completed/5.  A rule may conclude a boolean
head's opposite value (`is_feasible(?a, false)`): with a true body, and
none true for the value asked, the atom is false; with true bodies on
both sides it is a conflict, unknown, both rules named
(conflicting_rules/6, which postcondition_conflict/3 asks).
*/

:- multifile
    kb_eval:term_goal/2,
    kb_eval:term_eval/3.

:- discontiguous verification_property/1.

%  verification_(Name): a verification predicate Name/1, the property
%  tracebot:Name with the object `true`.  Each becomes its term's hook
%  clauses and a verification_property/1 fact with the full IRI
%  (first-argument indexed: every atom of a triple asks it).

term_expansion(verification_(Name), Clauses) :-
    iri(tracebot:Name, IRI),
    functor(Head, Name, 1),
    arg(1, Head, Thing),
    Clauses = [ verification_property(IRI),
                kb_eval:term_goal(Head, []),
                (kb_eval:term_eval(Head, C, R) :- eval_verification(Thing, IRI, C, R))
              ].

verification_(is_feasible).
verification_(is_successful).
verification_(is_functional).

eval_verification(Thing, Property, C, R) :-
    xsd(boolean, Bool),
    eval_completed(Thing, Property, true^^Bool, C, R).

%! completed_atom(+P, +O0, +Ctx, -O) is semidet.
%
%  triple(S, P, O0) is an atom of a defined head, O0 normalised to O.  In
%  rule bodies too, so `is_successful(?s, true)` of a sub-step that is
%  false makes its parent false.

completed_atom(P, O0, C, O) :-
    (   iri(rdf:type, P)
    ->  atom(O0),
        defined_head(O0, 1),
        O = O0
    ;   verification_property(P)
    ->  normalise_object(P, O0, C, O),
        xsd(boolean, Bool),
        O == true^^Bool
    ;   ground(O0),
        defined_head(P, 2),
        normalise_object(P, O0, C, O)
    ),
    !.

%! eval_completed(+S, +P, +O, +Ctx, -Result) is det.
%
%  The one result of the completed atom triple(S, P, O).

eval_completed(S, P, O, C, r(T, I, Support)) :-
    universal(I),
    (   triple_true(S, P, O, C, r(true, _, Sup))
    ->  T = true, Support = Sup
    ;   opposite_boolean(O, O2),
        triple_true(S, P, O2, C, r(true, _, Sup))
    ->  T = false, Support = Sup
    ;   once(owl_entailed(S, P, O, C, r(true, _, Sup)))
    ->  T = true, Support = Sup
    ;   triple_false(owl, S, P, O, C, r(false, _, Sup))
    ->  T = false, Support = Sup
    ;   rule_results(S, P, O, C, Results),
        (   iri(rdf:type, P) -> Head = O ; Head = P ),
        (   opposite_boolean(O, O2),
            rule_results(S, P, O2, C, Against),
            last(Against, Label2-r(true, _, Sup2)-_)
        ->  true
        ;   Label2 = none
        ),
        (   last(Results, Label-r(true, _, Sup)-_)
        ->  (   Label2 == none
            ->  T = true, Support = [rule(Label)|Sup]
            ;   T = unknown,
                conflict_support(O, Head, Label-Sup, Label2-Sup2, Support)
            )
        ;   Label2 \== none
        ->  T = false, Support = [rule(Label2)|Sup2]
        ;   completed(Results, Head, C, T, Support)
        )
    ).

%  rule_results(?S, +P, +O, +Ctx, -Results): the results Label-R-[S, O]
%  of the rule bodies for triple(S, P, O) (each with its own copy of the
%  asked arguments, for kb_focus), up to the first true one, else all of
%  them, at most max_results/1 (what an explanation lists).  Beyond that
%  the search goes on for a true body, then an undecided one, so that a
%  head with many bodies (a state with many fluents) is never completed
%  false because the one true body came late.

max_results(50).

rule_results(S, P, O, C, Results) :-
    max_results(Max),
    Max1 is Max + 1,
    findall(Label-R-[S, O], ( limit(Max1, derived(S, P, O, C, Label, R)),
                              ( R = r(true, _, _) -> ! ; true ) ),
            Results0),
    (   length(Results0, Max1),
        \+ last(Results0, _-r(true, _, _)-_)
    ->  length(Listed, Max),
        append(Listed, _, Results0),
        (   derived(S, P, O, C, Label, R), R = r(true, _, _)
        ->  Results = [Label-R-[S, O]]
        ;   derived(S, P, O, C, Label, R), R = r(unknown, _, _)
        ->  Results = [Label-R-[S, O]|Listed]
        ;   Results = Listed
        )
    ;   Results = Results0
    ).

%  A rule concluding `true` and one concluding `false` for the same
%  boolean head (a verifier and a postcondition, say) is a conflict:
%  unknown, not silently resolved, with both sides in the explanation,
%  the `true` side named first.

conflict_support(O, Head, For, Against, Support) :-
    xsd(boolean, Bool),
    (   O == true^^Bool
    ->  Yes = For, No = Against
    ;   Yes = Against, No = For
    ),
    Yes = LY-SY, No = LN-SN,
    append([[conflict(Head, LY, LN), rule(LY)|SY], [rule(LN)|SN]], Support).

%! conflicting_rules(?S, +P, +Ctx, -For, -Against, -Support) is nondet.
%
%  A rule concludes triple(S, P, true) (label For) and another
%  triple(S, P, false) (label Against), both with a true body: a
%  conflict eval_completed/5 reports as unknown.  Support has both
%  sides.  With S unbound, each subject a `false` rule concludes.

conflicting_rules(S, P, C, For, Against, Support) :-
    xsd(boolean, Bool),
    (   var(S)
    ->  findall(S0, derived(S0, P, false^^Bool, C, _, r(true, _, _)), Ss0),
        sort(Ss0, Ss),
        member(S, Ss)
    ;   true
    ),
    rule_results(S, P, false^^Bool, C, No),
    last(No, Against-r(true, _, SN)-_),
    rule_results(S, P, true^^Bool, C, Yes),
    last(Yes, For-r(true, _, SY)-_),
    conflict_support(true^^Bool, P, For-SY, Against-SN, Support).

opposite_boolean(O, O2) :-
    xsd(boolean, Bool),
    (   O == true^^Bool -> O2 = false^^Bool
    ;   O == false^^Bool -> O2 = true^^Bool
    ).

%  When no body is true, the rule results decide a defined head: false
%  if there are rules and every body is false, else unknown with what the
%  bodies miss: the decisive atoms (kb_focus.pl) when the caller reads
%  them, else all of them (which costs less when nobody reads them).

completed(Results, P, _, false, [completed(P)|Support]) :-
    Results \== [],
    forall(member(_-r(T, _, _)-_, Results), T == false),
    !,
    findall(rule(L, S), member(L-r(_, _, S)-_, Results), Support).
completed(Results, P, C, unknown, [undecided(P)|Missing]) :-
    (   ctx_explaining_decisive(C)
    ->  decisive_gaps(Results, Missing)
    ;   findall(Item, ( member(L-r(unknown, _, Sup)-_, Results),
                        undecided_item(L, Sup, Item) ), Missing0),
        list_to_set(Missing0, Missing)
    ).

%  What an undecided body lacks: its missing atoms, or else the rule
%  itself (its gap lies in a nested defined head).

undecided_item(Label, Support, rule(Label, M)) :-
    member(M, Support),
    gap(M).
undecided_item(Label, Support, rule(Label)) :-
    \+ ( member(M, Support), gap(M) ).

%  What a body lacks: an atom, or a verdict it may not take (GMP mode,
%  an unvalidated model: kb_validation.pl).

gap(missing(_)).
gap(unvalidated(_, _)).

