/*  TraceKB: SWRL rules and class definitions, evaluated backward.
*/
:- module(kb_swrl,
          [ derived/6,                % ?S, +P, ?O, +Ctx, -Label, -Result
            derivable/3,              % +P, ?O, +Ctx
            rule_gaps/5               % ?S, ?P, ?O, +Ctx, -Gaps
          ]).
:- use_module(library(lists)).
:- use_module(library(apply)).
:- use_module(library(solution_sequences)).
:- use_module(kb_store, [rule_for/5, rule_for/6, class_definition/2]).
:- use_module(kb_model, [iri/2, subclass_of/3]).
:- use_module(kb_expand).
:- use_module(kb_ctx, [ctx_view/2, ctx_explaining/1, ctx_explaining_decisive/1, found/1, set_found/1, fresh/2]).
:- use_module(kb_focus, [decisive_gaps/2]).
:- use_module(kb_memo, [cached/5, nested/2, tabled/3, deriving/0]).
:- use_module(kb_class_expr, [definition_result/5]).
:- use_module(kb_builtins, [computing_builtin/1]).
:- use_module(kb_eval, [eval/3]).

goal_expansion(G0, G) :- kb_goal_expansion(G0, G).

/** <module> Rules: SWRL pre- and postconditions

Rules and class definitions, evaluated backward against the current
scope (QUERY_LANGUAGE.md section 6), never forward-materialised, so a
retraction changes what they derive at once and as-of queries see their
conclusions as they were.  The rules come from ontology and rule files
(kb_store:rule_for/5, compiled by kb/swrl.py and kb/swrl_text.py); their
bodies are queries, evaluated by eval/3, their built-ins by
kb_builtins.pl.

Rules for the sub-classes of a class count for it; definitions only for
the class itself, since trying the definition of every sub-class would
make each type question walk the ontology.  A derived fact is true when
a rule body is; a body that is not decided explains an unknown head.  A
derivation never re-enters an atom it is deriving and nests at most
eight deep (kb_memo:nested/2), so recursive rules and cyclic definitions
terminate; an atom with an unbound argument re-entered yields the
results found so far, and its derivation is repeated until it finds no
new one (kb_memo:tabled/3), so a recursive rule over a cycle finds them
all.  A body is evaluated in an order planned once per rule and
binding pattern, from what the head binds.

What a head's rules decide when none is true, for the heads that are
completed, is kb_term_verification.pl's.
*/

%! derived(?S, +P, ?O, +Ctx, -Label, -Result) is nondet.
%
%  A result of a rule (labelled Label) or of a class definition (Label
%  `definition(Class)`) for triple(S, P, O), one per body result.  An
%  atom no rule or definition can conclude (derivable/3) opens no table:
%  most atoms of a query (0.6 µs of an ask of a triple pattern's 4 µs in
%  its evaluation, issue 21).

derived(S, P, O, C, Label, R) :-
    (   ground(S-O)
    ->  derivation(S, P, O, C, Label, R)
    ;   derivable(P, O, C)
    ->  tabled(S-P-O, Label-R, derivation(S, P, O, C, Label, R))
    ).

derivation(S, P, O, C, Label, R) :-
    atom(P),
    iri(rdf:type, P),
    atom(O),
    !,
    ctx_view(C, View),
    (   rule_classes(O, View, Classes),
        member(O1, Classes),
        rule_for(P, Label, S, O1, Body0, Rule),
        rule_result(Rule, Body0, S, P, O1, C, R)
    ;   nonvar(S),
        class_definition(O, Expression),
        Label = definition(O),
        nested(S-P-O, definition_result(S, O, Expression, C, R))
    ).
derivation(S, P, O, C, Label, R) :-
    atom(P),
    rule_for(P, Label, S, O, Body0, Rule),
    rule_result(Rule, Body0, S, P, O, C, R).

%  derivable(+P, ?O, +Ctx): rules or a class definition may conclude
%  triple(_, P, O), as derived/6 looks for them; only such atoms are worth
%  remembering, or searching for what their rules miss.

%! derivable(+P, ?O, +Ctx) is semidet.
%
%  Rules or a class definition may conclude triple(_, P, O), as
%  derived/6 looks for them; only such atoms are worth remembering, or
%  searching for what their rules miss.

derivable(P, O, C) :-
    atom(P),
    iri(rdf:type, P),
    atom(O),
    !,
    (   class_definition(O, _)
    ->  true
    ;   ctx_view(C, View),
        rule_classes(O, View, Classes),
        Classes \== []
    ).
derivable(P, _, _) :-
    atom(P),
    rule_for(P, _, _, _, _),
    !.

%  rule_classes(+Class, +View, -Classes): the classes at or below Class
%  that rule heads conclude, so a type question tries only their rules.
%  A head with a variable class concludes Class itself.

rule_classes(Class, View, Classes) :-
    cached(Class, rule_classes, View, Classes, rule_classes_below(Class, View, Classes)).

rule_classes_below(Class, View, Classes) :-
    iri(rdf:type, Type),
    findall(K, ( rule_for(Type, _, _, K0, _),
                 (   var(K0) -> K = Class
                 ;   atom(K0), subclass_of(K0, Class, View), K = K0
                 ) ),
            Ks),
    sort(Ks, Classes).

rule_result(Rule, Body0, S, P, O, C, R) :-
    body_plan(Rule, S, O, Body0, Plan),
    plan_body(Plan, Body0, Body),
    (   found(C) -> C1 = C ; fresh(C, C1) ),
    nested(S-P-O, eval(Body, C1, R)),
    after_body_result(R, C1).

%  Once a body is unknown for some binding, only a true one can change
%  what the rule says, so the rest of the body's search looks for true
%  results only; an explanation wants every gap and searches on.

after_body_result(r(unknown, _, _), C) :-
    \+ ctx_explaining(C),
    !,
    set_found(C).
after_body_result(_, _).

%  body_plan(+Rule, +S, +O, +Body, -Plan): the order in which to evaluate
%  the rule's body goals (their positions), for the head arguments bound
%  as S and O are now; computed once per rule (Rule is its Id) and
%  binding pattern.

body_plan(Rule, S, O, Body, Plan) :-
    (   var(S) -> BS = s ; BS = 'S' ),
    (   var(O) -> BO = o ; BO = 'O' ),
    cached(Rule, plan(BS, BO), now, Plan, ordered_positions(Body, Plan)).

ordered_positions(Body, Plan) :-
    order_body(Body, [], Ordered),
    positions(Ordered, Body, [], Plan).

positions([], _, _, []).
positions([Goal|Goals], Body, Used, [I|Is]) :-
    nth1(I, Body, G),
    G == Goal,
    \+ memberchk(I, Used),
    !,
    positions(Goals, Body, [I|Used], Is).

%  plan_body(+Plan, +Body, -Goals): the goals in plan order, read with
%  OWL entailment as holds/3 reads them: a told `verifies(V, A)`
%  satisfies a body atom `isVerifiedBy(A, V)`.

plan_body(Plan, Body, Goals) :-
    maplist(planned_goal(Body), Plan, Goals).

planned_goal(Body, I, Goal) :-
    nth1(I, Body, G),
    entailing_goal(G, Goal).

entailing_goal(triple(S, P, O), holds(S, P, O)) :- !.
entailing_goal(G, G).

%  order_body(+Goals, +BoundVars, -Ordered): the goals whose subject (or
%  object) is known go first, so a body is walked from what the head
%  binds instead of enumerating every fact of its first atom.

order_body([], _, []) :- !.
order_body(Goals, Bound, [Best|Ordered]) :-
    foldl(better_goal(Bound), Goals, none-(-1), Best-_),
    selectchk(Best, Goals, Rest),
    term_variables(Best, Vars),
    append(Vars, Bound, Bound1),
    order_body(Rest, Bound1, Ordered).

better_goal(Bound, Goal, Best0-Score0, Best-Score) :-
    goal_score(Goal, Bound, Score1),
    (   Score1 > Score0 -> Best-Score = Goal-Score1 ; Best-Score = Best0-Score0 ).

goal_score(triple(S, _, O), Bound, Score) :- !,
    known(S, Bound, KS),
    known(O, Bound, KO),
    Score is 2 * KS + KO.
goal_score(has_type(X, Class), Bound, Score) :- !,
    known(X, Bound, KX),
    (   atom(Class) -> Score is 2 * KX ; Score is 2 * KX - 1 ).
goal_score(builtin(Name, Args), Bound, Score) :- !,
    (   computing_builtin(Name), Args = [_|Inputs] -> true ; Inputs = Args ),
    (   known(Inputs, Bound, 1) -> Score = 3 ; Score = -1 ).
goal_score(_, _, 0).

known(T, Bound, K) :-
    (   term_variables(T, Vs), forall(member(V, Vs), ( member(B, Bound), B == V )) -> K = 1 ; K = 0 ).

%! rule_gaps(?S, ?P, ?O, +Ctx, -Gaps) is det.
%
%  Gaps are `rule(Label, missing(Atom))` items, what rule bodies for
%  triple(S, P, O) miss: the decisive ones (kb_focus.pl), or all of them
%  when the caller asked for all.  Only the outermost residual collects
%  them, and only for an explanation: doing it inside derivations would
%  re-derive at every level.

rule_gaps(S, P, O, C, Gaps) :-
    (   ctx_explaining(C),
        \+ deriving,
        derivable(P, O, C)
    ->  findall(Label-R-[S, O], limit(20, ( derived(S, P, O, C, Label, R),
                                            R = r(unknown, _, _) )),
                Results),
        results_gaps(Results, C, Gaps)
    ;   Gaps = []
    ).

results_gaps(Results, C, Gaps) :-
    (   ctx_explaining_decisive(C)
    ->  decisive_gaps(Results, Gaps)
    ;   findall(rule(Label, Missing),
                ( member(Label-r(_, _, Support)-_, Results),
                  member(Missing, Support),
                  Missing = missing(_) ),
                Gaps0),
        list_to_set(Gaps0, Gaps)
    ).

