/*  TraceKB: compile-time expansion of constant IRIs in the evaluator.
*/
:- module(kb_expand,
          [ kb_goal_expansion/2       % +Goal0, -Goal
          ]).
:- use_module(kb_model, [iri/2]).

/** <module> Constant IRIs expanded when the evaluator is compiled

The evaluator names vocabulary by prefixed names (`iri(rdf:type, T)`,
`typed(X, owl:'TransitiveProperty', V)`) on its hottest paths.
goal_expansion/2 is local to the module being compiled, so each evaluator
module that wants the expansion declares

    goal_expansion(G0, G) :- kb_goal_expansion(G0, G).

and this module holds the rules once.  A module using typed/3 must import
kb_store, which the expansion calls.
*/

%! kb_goal_expansion(+Goal0, -Goal) is semidet.
%
%  `iri(Prefixed, IRI)` with a constant Prefixed becomes `IRI = Full`;
%  `typed(X, Class, View)` with a constant Class (kb_facts.pl) becomes the
%  store lookup of `X rdf:type Class`.  Fails for anything else, or when
%  the prefix is not known at compile time.

kb_goal_expansion(iri(Prefixed, IRI), IRI = Full) :-
    ground(Prefixed),
    catch(iri(Prefixed, Full), _, fail).
kb_goal_expansion(typed(X, Class0, V), stored(pos, X, Type, Class, _, _, _, V)) :-
    ground(Class0),
    catch(( iri(Class0, Class), iri(rdf:type, Type) ), _, fail).
