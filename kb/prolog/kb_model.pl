/*  TraceKB: RDFS terminology.
*/
:- module(kb_model,
          [ subclass_of/3,            % ?Sub, ?Super, +View
            subproperty_of/3,         % ?Sub, ?Super, +View
            iri/2                     % +PrefixedName, -IRI
          ]).
:- use_module(library(lists)).
:- use_module(library(apply)).
:- use_module(library(ordsets)).
:- use_module(library(solution_sequences)).
:- use_module(kb_terms).
:- use_module(kb_store).

%  iri(+Prefixed, -IRI) with a constant argument is expanded when this
%  file is compiled: subclass_of/3 is called for every type question.

goal_expansion(iri(Prefixed, IRI), IRI = Full) :-
    ground(Prefixed),
    catch(expand_resource(Prefixed, Full), _, fail).

/** <module> Terminology closure

subclass_of/3 and subproperty_of/3 are the reflexive-transitive closures
of `rdfs:subClassOf` and `rdfs:subPropertyOf` as believed in a view.  They
are computed from the stored facts at query time, so telling or untelling
a terminology triple takes effect at once and as-of queries see the
terminology as it was.  The walks keep a visited set: real ontologies
contain cycles (TraceBot's Grab and Grasp are subclasses of each other).

The KnowRob activity predicates, which map onto DUL/SOMA triples, are a
term of the query language and have their own file, kb_term_activity.pl.
*/

%! iri(+Prefixed, -IRI) is det.

iri(Term, IRI) :-
    expand_resource(Term, IRI).

%! subclass_of(?Sub, ?Super, +View) is nondet.

subclass_of(Sub, Super, View) :-
    iri(rdfs:subClassOf, P),
    rel_closure(P, Sub, Super, View).

%! subproperty_of(?Sub, ?Super, +View) is nondet.

subproperty_of(Sub, Super, View) :-
    iri(rdfs:subPropertyOf, P),
    rel_closure(P, Sub, Super, View).

rel_closure(P, X, Y, View) :-
    nonvar(X),
    !,
    reachable(up, P, X, View, All),
    member(Y, All).
rel_closure(P, X, Y, View) :-
    nonvar(Y),
    !,
    reachable(down, P, Y, View, All),
    member(X, All).
rel_closure(P, X, Y, View) :-
    distinct(X, stored(pos, X, P, _, _, _, _, View)),
    rel_closure(P, X, Y, View).

%  Closures in the view `now` are cached until the terminology changes;
%  as-of views are computed afresh.

:- dynamic closure_cache/5.           % Generation, P, Direction, From, All

reachable(Dir, P, X, now, All) :-
    !,
    terminology_generation(G),
    (   closure_cache(G, P, Dir, X, All0)
    ->  All = All0
    ;   walk(Dir, P, [X], [X], now, All),
        cache_closure(G, P, Dir, X, All)
    ).
reachable(Dir, P, X, View, All) :-
    walk(Dir, P, [X], [X], View, All).

cache_closure(G, P, Dir, X, All) :-
    (   closure_cache(G0, _, _, _, _), G0 \== G
    ->  retractall(closure_cache(_, _, _, _, _))
    ;   true
    ),
    (   predicate_property(closure_cache(_, _, _, _, _), number_of_clauses(N)),
        N > 100000
    ->  retractall(closure_cache(_, _, _, _, _))
    ;   true
    ),
    assertz(closure_cache(G, P, Dir, X, All)).

walk(_, _, [], Visited, _, Visited) :- !.
walk(Dir, P, Frontier, Visited0, View, Visited) :-
    findall(N, (member(F, Frontier), step(Dir, P, F, N, View)), Ns0),
    sort(Ns0, Ns),
    ord_subtract(Ns, Visited0, New),
    ord_union(Visited0, New, Visited1),
    walk(Dir, P, New, Visited1, View, Visited).

step(up, P, X, Y, View) :-
    stored(pos, X, P, Y, _, _, _, View),
    atom(Y).
step(down, P, Y, X, View) :-
    stored(pos, X, P, Y, _, _, _, View),
    atom(X).
