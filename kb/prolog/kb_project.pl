/*  TraceKB: kb_project and kb_unproject.
*/
:- module(kb_project,
          [ project/4,                % +Goal, +TxTime, +Ctx, -Changes
            unproject/4,              % +Goal, +TxTime, +Ctx, -Changes
            load_triples/4            % +Triples, +TxTime, +Ctx, -Changes
          ]).
:- use_module(library(lists)).
:- use_module(library(apply)).
:- use_module(library(error)).
:- use_module(kb_syntax).
:- use_module(kb_terms).
:- use_module(kb_store).
:- use_module(kb_model).
:- use_module(kb_eval, [eval/3]).
:- use_module(kb_whitelist, [check_goal/1]).
:- use_module(kb_scope, [time_value/2]).
:- use_module(kb_facts, [boolean_property/2, check_resource/1]).
:- use_module(kb_term_triple, [unit_value/3]).
:- use_module(kb_term_activity, [model_definition/2, ask_only_head/1]).

/** <module> Projection: telling and untelling

project/4 turns a projectable goal (QUERY_LANGUAGE.md section 7) into
specifications of records, binds the IRIs that new_iri mints, checks that
every record is ground, and then applies the records one by one inside a
transaction, so a projection is stored whole or not at all.  Changes is
the concrete change list the journal keeps (kb_store:apply_changes/2).

Applying a positive record merges it with the current records of the same
fact that overlap or touch its valid time; `until T` truncates an open
record instead.  A record ends the belief in the overlapping part of a
record of the opposite polarity: the newest tell wins.
*/

%! project(+Goal, +TxTime, +Ctx, -Changes) is det.

project(Goal, Tx, Ctx, Changes) :-
    universal_scope(Scope),
    phrase(specs(Goal, Scope, Ctx), Specs),
    maplist(check_spec, Specs),
    transaction(apply_specs(Specs, Tx, Changes)).

%! unproject(+Goal, +TxTime, +Ctx, -Changes) is det.
%
%  Ends the belief in every current record matching Goal, in every
%  valid-time scope.

unproject(Goal, Tx, Ctx, Changes) :-
    phrase(patterns(Goal, Ctx), Patterns),
    findall(Change, ( member(Pattern, Patterns),
                      matching_record(Pattern, Change) ), Changes0),
    sort(Changes0, Changes),
    transaction(apply_changes(Tx, Changes)).

%! load_triples(+Triples, +TxTime, +Ctx, -Changes) is det.
%
%  Stores `t(S, P, O)` terms from an ontology file with the universal
%  scope.  Triples that are already believed add nothing.

load_triples(Triples, Tx, Ctx, Changes) :-
    universal_scope(Scope),
    maplist(triple_spec(Scope, Ctx), Triples, Specs),
    maplist(check_spec, Specs),
    transaction(apply_specs(Specs, Tx, Changes)).

triple_spec(Scope, Ctx, t(S, P, O0), spec(pos, S, P, O, Scope)) :-
    object_value(P, O0, Ctx, O).

universal_scope(merge(0.0, 1.0Inf)).

%  Collecting specifications: spec(Kind, S, P, O, Scope) where Scope is
%  merge(Since, Until) or truncate(Until).

specs(G, _, _) -->
    { var(G), !, instantiation_error(G) }.
specs([], _, _) --> !.
specs([G|Gs], Scope, C) --> !,
    specs(G, Scope, C),
    specs(Gs, Scope, C).
specs((A, B), Scope, C) --> !,
    specs(A, Scope, C),
    specs(B, Scope, C).
specs(occurs(E) during [S0, U0], Scope, C) --> !,
    { (   nonvar(S0), nonvar(U0)
      ->  time_value(S0, S), time_value(U0, U),
          (   S =< U -> true ; domain_error(interval, [S0, U0]) )
      ;   true
      )
    },
    interval_specs(E, S0, U0, Scope, C).
specs(G during [S0, U0], _, C) --> !,
    { time_value(S0, S), time_value(U0, U),
      (   S =< U -> true ; domain_error(interval, [S0, U0]) ) },
    specs(G, merge(S, U), C).
specs(G since T0, _, C) --> !,
    { time_value(T0, T) },
    specs(G, merge(T, 1.0Inf), C).
specs(G until T0, _, C) --> !,
    { time_value(T0, T) },
    specs(G, truncate(T), C).
specs(\+ G, Scope, C) --> !,
    { phrase(specs(G, Scope, C), Positive) },
    negated(Positive).
specs(closed(triple(S0, P0, _)), Scope, _) --> !,
    { expand_term_iris(S0-P0, S-P) },
    [spec(closed, S, P, -, Scope)].
specs(new_iri(X), _, C) --> !,
    { eval(new_iri(X), C, _) }.
specs(new_iri(X, Class), Scope, C) --> !,
    { eval(new_iri(X, Class), C, _),
      iri(rdf:type, Type)
    },
    [spec(pos, X, Type, Class, Scope)].
specs(triple(S, P, O), Scope, C) --> !,
    triple_specs(S, P, O, Scope, C).
specs(holds(S, P, O), Scope, C) -->
    { unit_value(O, Factor, V) }, !,
    { must_be(number, V), SI is V * Factor },
    triple_specs(S, P, SI, Scope, C).
specs(holds(S, P, O), Scope, C) --> !,
    triple_specs(S, P, O, Scope, C).
specs(has_type(X, Class), Scope, C) --> !,
    { iri(rdf:type, Type) },
    triple_specs(X, Type, Class, Scope, C).
specs(event_interval(E, B, U), Scope, C) --> !,
    interval_specs(E, B, U, Scope, C).
specs(G, _, _) -->
    { ask_only_head(G) }, !,
    { not_projectable(G) }.
specs(G, Scope, C) -->
    { model_definition(G, Body) }, !,
    specs(Body, Scope, C).
specs(G, _, _) -->
    { not_projectable(G) }.

triple_specs(S, P, O0, Scope, C) -->
    { object_value(P, O0, C, O) },
    [spec(pos, S, P, O, Scope)].

negated([]) --> [].
negated([spec(pos, S, P, O, Scope)|T]) --> !,
    [spec(neg, S, P, O, Scope)],
    negated(T).
negated([spec(_, S, P, O, _)|_]) -->
    { domain_error(negatable_fact, triple(S, P, O)) }.

%  `occurs(E) during [B, U]` tells E's interval, as KnowRob projects an
%  event's time: like event_interval(E, B, U), in the enclosing scope,
%  since the interval is data about E, not the valid time of a fact.
%
%  An event's interval individual is reused when the event has one;
%  begin and end replace earlier values.  A new one is a dul:TimeInterval
%  minted in the store's own namespace (tracebot:TimeInterval_...), as
%  new_iri/1 mints there too: DUL's namespace is DUL's, not ours.  An endpoint left unbound is
%  not stated, so an action can be told when it starts and when it ends.

interval_specs(E, B0, U0, Scope, C) -->
    { must_be(atom, E),
      (   var(B0), var(U0) -> instantiation_error(event_interval(E, B0, U0)) ; true ),
      iri(dul:hasTimeInterval, HasI),
      iri(soma:hasIntervalBegin, HasB),
      iri(soma:hasIntervalEnd, HasE),
      (   current_record(pos, E, HasI, I, _, _, _)
      ->  Fresh = false
      ;   eval(new_iri(I, tracebot:'TimeInterval'), C, _),
          Fresh = true
      )
    },
    (   { Fresh == true }
    ->  { iri(rdf:type, Type), iri(dul:'TimeInterval', TI) },
        [ spec(pos, I, Type, TI, Scope), spec(pos, E, HasI, I, Scope) ]
    ;   []
    ),
    endpoint_spec(I, HasB, B0, Scope),
    endpoint_spec(I, HasE, U0, Scope).

endpoint_spec(_, _, T, _) -->
    { var(T) }, !.
endpoint_spec(I, P, T0, Scope) -->
    { time_value(T0, T) },
    [spec(replace, I, P, T, Scope)].

not_projectable(G) :-
    (   callable(G)
    ->  functor(G, Name, Arity),
        (   check_goal(G)
        ->  permission_error(project, procedure, Name/Arity)
        ;   existence_error(procedure, Name/Arity)
        )
    ;   type_error(callable, G)
    ).

object_value(P, O0, C, O) :-
    expand_term_iris(O0, O1),
    (   atom(P), (O1 == true ; O1 == false),
        boolean_property(P, C)
    ->  xsd(boolean, T),
        O = O1^^T
    ;   O = O1
    ).

check_spec(spec(Kind, S, P, O, _)) :-
    (   ground(S-P-O)
    ->  true
    ;   instantiation_error(triple(S, P, O))
    ),
    must_be_resource(S),
    must_be_resource(P),
    (   Kind == closed
    ->  true
    ;   must_be_value(O)
    ).

must_be_resource(X) :-
    (   atom(X)
    ->  atom_length(X, Len),
        (   Len =< 8192
        ->  true
        ;   representation_error(max_iri_length)
        )
    ;   type_error(resource, X)
    ).

must_be_value(O) :-
    (   atom(O) -> must_be_resource(O)
    ;   number(O) -> true
    ;   string(O) -> true
    ;   O = _^^T, atom(T) -> true
    ;   O = term(_) -> true
    ;   type_error(literal, O)
    ).

%  Applying specifications against the current records.

apply_specs([], _, []).
apply_specs([Spec|Specs], Tx, Changes) :-
    spec_changes(Spec, Changes0),
    apply_changes(Tx, Changes0),
    apply_specs(Specs, Tx, Changes1),
    append(Changes0, Changes1, Changes).

spec_changes(spec(replace, S, P, O, Scope), Changes) :-
    !,
    findall(end(pos, S, P, O1, Si, Un, TF),
            ( current_record(pos, S, P, O1, Si, Un, TF), O1 \== O ),
            Ends),
    spec_changes(spec(pos, S, P, O, Scope), Adds),
    append(Ends, Adds, Changes).
spec_changes(spec(Kind, S, P, O, truncate(T)), Changes) :-
    !,
    findall(R, ( current_record(Kind, S, P, O, Si, Un, TF),
                 Un =:= inf, Si =< T,
                 member(R, [end(Kind, S, P, O, Si, Un, TF),
                            add(Kind, S, P, O, Si, T)]) ),
            Truncated),
    (   Truncated == []
    ->  spec_changes(spec(Kind, S, P, O, merge(0.0, T)), Changes)
    ;   Changes = Truncated
    ).
spec_changes(spec(Kind, S, P, O, merge(A, B)), Changes) :-
    (   current_record(Kind, S, P, O, Si, Un, _),
        Si =< A, Un >= B
    ->  Same = []
    ;   findall(Si-Un-TF,
                ( current_record(Kind, S, P, O, Si, Un, TF),
                  Si =< B, Un >= A ),
                Touching),
        foldl(widen, Touching, A-B, A1-B1),
        findall(end(Kind, S, P, O, Si, Un, TF), member(Si-Un-TF, Touching), Ends),
        append(Ends, [add(Kind, S, P, O, A1, B1)], Same)
    ),
    opposite_changes(Kind, S, P, O, A, B, Opposite),
    append(Same, Opposite, Changes).

widen(Si-Un-_, A0-B0, A-B) :-
    A is min(Si, A0),
    B is max(Un, B0).

%  The newest tell wins: a fact ends the overlapping part of a negative
%  fact and vice versa.  The parts outside [A,B] are kept.

opposite_changes(Kind, S, P, O, A, B, Changes) :-
    (   opposite(Kind, Other)
    ->  findall(C, ( current_record(Other, S, P, O, Si, Un, TF),
                     Si =< B, Un >= A,
                     remainder_change(Other, S, P, O, Si, Un, TF, A, B, C) ),
                Changes)
    ;   Changes = []
    ).

opposite(pos, neg).
opposite(neg, pos).

remainder_change(K, S, P, O, Si, Un, TF, _, _, end(K, S, P, O, Si, Un, TF)).
remainder_change(K, S, P, O, Si, _, _, A, _, add(K, S, P, O, Si, A)) :-
    Si < A.
remainder_change(K, S, P, O, _, Un, _, _, B, add(K, S, P, O, B, Un)) :-
    Un > B.

%  Unprojection patterns: pattern(Kind, S, P, O).

patterns(G, _) -->
    { var(G), !, instantiation_error(G) }.
patterns([], _) --> !.
patterns([G|Gs], C) --> !,
    patterns(G, C),
    patterns(Gs, C).
patterns((A, B), C) --> !,
    patterns(A, C),
    patterns(B, C).
patterns(G during _, C) --> !, patterns(G, C).
patterns(G since _, C) --> !, patterns(G, C).
patterns(G until _, C) --> !, patterns(G, C).
patterns(\+ G, C) --> !,
    { phrase(patterns(G, C), Ps) },
    negated_patterns(Ps).
patterns(closed(triple(S, P, _)), _) --> !,
    [pattern(closed, S, P, -)].
patterns(triple(S, P, O), C) --> !,
    triple_pattern(S, P, O, C).
patterns(holds(S, P, O), C) --> !,
    triple_pattern(S, P, O, C).
patterns(has_type(X, Class), C) --> !,
    { iri(rdf:type, Type) },
    triple_pattern(X, Type, Class, C).
patterns(G, _) -->
    { ask_only_head(G) }, !,
    { not_projectable(G) }.
patterns(G, C) -->
    { model_definition(G, Body) }, !,
    patterns(Body, C).
patterns(G, _) -->
    { not_projectable(G) }.

triple_pattern(S, P, O0, C) -->
    { check_resource(S),
      check_resource(P),
      (   var(O0) -> O = O0 ; object_value(P, O0, C, O) )
    },
    [pattern(pos, S, P, O)].

negated_patterns([]) --> [].
negated_patterns([pattern(pos, S, P, O)|T]) --> !,
    [pattern(neg, S, P, O)],
    negated_patterns(T).
negated_patterns([pattern(_, S, P, O)|_]) -->
    { domain_error(negatable_fact, triple(S, P, O)) }.

matching_record(pattern(Kind, S, P, O), end(Kind, S1, P1, O1, Si, Un, TF)) :-
    copy_term(S-P-O, S1-P1-O2),
    (   var(O2) -> true
    ;   numeric_literal(O2) -> true
    ;   O1 = O2
    ),
    current_record(Kind, S1, P1, O1, Si, Un, TF),
    (   numeric_literal(O2)
    ->  same_value(O1, O2)
    ;   true
    ).
