/*  Tests of kb_eval.pl: the three-valued core and the term hooks.
*/
:- use_module(library(plunit)).
:- use_module(library(lists)).
:- use_module(library(apply)).
:- use_module(library(readutil)).
:- use_module(kb_api).

:- begin_tests(kb_eval).

:- include('kb_testing.plt').

%  c1 is white (stored), c2 is not blue (a negative fact), c3's only
%  colour is red (closed); nothing is known about c4.

colours :-
    fresh,
    tell("triple(c1, tracebot:hasColor, white)"),
    tell("\\+ triple(c2, tracebot:hasColor, blue)"),
    tell("[triple(c3, tracebot:hasColor, red), closed(triple(c3, tracebot:hasColor, _))]").

test(conjunction_is_kleene) :-
    colours,
    ask("triple(c1, tracebot:hasColor, white), triple(c4, tracebot:hasColor, white)", unknown),
    ask("triple(c4, tracebot:hasColor, white), triple(c2, tracebot:hasColor, blue)", false),
    ask("triple(c4, tracebot:hasColor, white), fail", false),
    ask("triple(c1, tracebot:hasColor, white), true", true).
test(disjunction_is_kleene) :-
    colours,
    ask("triple(c4, tracebot:hasColor, white) ; true", true),
    ask("triple(c4, tracebot:hasColor, white) ; fail", unknown),
    ask("triple(c2, tracebot:hasColor, blue) ; fail", false).
test(negation_swaps_true_and_false) :-
    colours,
    ask("\\+ triple(c2, tracebot:hasColor, blue)", true),
    ask("\\+ triple(c1, tracebot:hasColor, white)", false),
    ask("not(triple(c4, tracebot:hasColor, white))", unknown).
test(naf_is_closed_world) :-
    colours,
    ask("naf(triple(c4, tracebot:hasColor, white))", true),
    ask("naf(triple(c1, tracebot:hasColor, white))", false).
test(if_then_else_waits_for_a_decided_condition) :-
    colours,
    ask("(triple(c1, tracebot:hasColor, white) -> true ; fail)", true),
    ask("(triple(c2, tracebot:hasColor, blue) -> fail ; true)", true),
    ask("(triple(c4, tracebot:hasColor, white) -> true ; true)", unknown).
test(once_ignore_limit_findall_forall) :-
    colours,
    ask("once(member(X, [1, 2]))", true, [['X'=1]]),
    ask("ignore(triple(c4, tracebot:hasColor, white))", true),
    ask("limit(1, member(X, [1, 2]))", true, [['X'=1]]),
    ask("findall(C, triple(c3, tracebot:hasColor, C), L)", true, [[_, 'L'=L]]),
    iri(red, Red),
    assertion(L == [Red]),
    ask("forall(triple(c3, tracebot:hasColor, C), C == blue)", false),
    ask("forall(triple(c3, tracebot:hasColor, C), atom(C))", true).
%  After an open pattern (c1's colours are not closed) the unbound variable
%  stands for the colours not known, any of which could be blue: a
%  built-in over it is unknown, not false.  After a closed one (c3) it is
%  refuted.  The known values stay true solutions.

test(a_builtin_after_an_open_pattern_is_not_refuted) :-
    colours,
    ask("triple(c1, tracebot:hasColor, X), X == blue", unknown),
    ask("triple(c1, tracebot:hasColor, X), X = blue", unknown),
    ask("triple(c1, tracebot:hasColor, X), X @> zzz", unknown),
    ask("triple(c1, tracebot:hasColor, X), \\+ atom(X)", unknown),
    ask("triple(c1, tracebot:hasColor, X), f(X) = g(blue)", false),
    ask("triple(c3, tracebot:hasColor, X), X == blue", false),
    ask("triple(c3, tracebot:hasColor, X), X = blue", false),
    iri(white, W),
    ask("triple(c1, tracebot:hasColor, X), X \\== blue", true, [['X'=W]]),
    ask("triple(c1, tracebot:hasColor, X), X == white", true, [['X'=W]]).
%  A construct that closes a goal over an open variable cannot take a
%  true instance (about a known value) for the unknown ones: c1 has
%  colours not known, which need not be white or atoms.

test(closing_a_goal_over_an_open_variable_decides_only_its_refutation) :-
    colours,
    tell("triple(white, rdf:type, tracebot:'Colour')"),
    ask("forall(triple(c1, tracebot:hasColor, C), triple(C, rdf:type, tracebot:'Colour'))", unknown),
    ask("forall(triple(c3, tracebot:hasColor, C), triple(C, rdf:type, tracebot:'Colour'))", unknown),
    tell("triple(red, rdf:type, tracebot:'Colour')"),
    ask("forall(triple(c3, tracebot:hasColor, C), triple(C, rdf:type, tracebot:'Colour'))", true),
    ask("triple(c1, tracebot:hasColor, C), \\+ triple(C, rdf:type, tracebot:'Colour')", unknown),
    ask("triple(c1, tracebot:hasColor, C), naf(triple(C, rdf:type, tracebot:'Colour'))", unknown),
    ask("triple(c1, tracebot:hasColor, C), \\+ C = white", unknown),
    ask("triple(c1, tracebot:hasColor, C), (C = white -> fail ; true)", unknown),
    ask("triple(c1, tracebot:hasColor, C), once(triple(C, rdf:type, tracebot:'Colour')), C == red", unknown),
    ask("triple(c1, tracebot:hasColor, C), findall(T, triple(C, rdf:type, T), L), L == []", unknown),
    ask("triple(c1, tracebot:hasColor, C), ignore(C = red), C == blue", unknown).
test(call_n_is_checked_and_evaluated) :-
    colours,
    ask("call(triple(c1), tracebot:hasColor, white)", true),
    ask("G = triple(c1, tracebot:hasColor, white), call(G)", true).
test(lists_are_conjunctions) :-
    colours,
    ask("[triple(c1, tracebot:hasColor, white), triple(c2, tracebot:hasColor, blue)]", false),
    ask("[]", true).
test(an_unknown_predicate_is_an_existence_error) :-
    colours,
    refusal("frobnicate(c1)", Type),
    assertion(Type == existence_error).

%  eval/3 and exists_truth/4 directly, in a context of kb_ctx.pl.

test(eval_yields_results_with_support) :-
    colours,
    kb_ctx:new_ctx(now, 2000.0, cover(2000.0, 2000.0), true, Ctx),
    iri(c1, C1), iri(tracebot:hasColor, P), iri(white, W),
    findall(R, kb_eval:eval(triple(C1, P, O), Ctx, R), Rs),
    assertion(Rs = [r(true, _, [fact(C1, P, W, _, _, _)])|_]),
    assertion(O == W ; var(O)),
    kb_eval:exists_truth(triple(C1, P, W), Ctx, T, _),
    assertion(T == true).
test(builtin_result_keeps_the_goal_of_the_support) :-
    kb_ctx:new_ctx(now, 0.0, any, false, Ctx),
    kb_eval:builtin_result(atom_length(abc, N), Ctx, R),
    assertion(R = r(true, _, [builtin(atom_length(abc, 3))])),
    assertion(N == 3),
    kb_eval:builtin_result(atom_length(abc, 4), Ctx, R2),
    assertion(R2 = r(false, _, [builtin(atom_length(abc, 4))])).
test(tolerant_context_makes_instantiation_errors_unknown) :-
    kb_ctx:new_ctx(now, 0.0, any, false, Ctx0),
    kb_ctx:tolerant(Ctx0, [], Ctx),
    kb_eval:builtin_result(_ > 1, Ctx, R),
    assertion(R = r(unknown, _, [missing(_ > 1)])),
    catch(kb_eval:builtin_result(_ > 1, Ctx0, _), error(E, _), true),
    assertion(E == instantiation_error).

%  The hooks: every term is claimed by one term file, evaluated by it,
%  and the core loads none of them.

term_files([kb_scope, kb_term_triple, kb_term_temporal, kb_term_activity,
            kb_term_terminology, kb_term_verification, kb_builtins]).

test(each_term_is_claimed_once) :-
    findall(N/A, ( clause(kb_eval:term_goal(G, _), true), functor(G, N, A) ), PIs),
    msort(PIs, Sorted),
    sort(PIs, Set),
    assertion(Sorted == Set),
    length(Set, Count),
    assertion(Count > 60).
test(each_term_goal_has_an_evaluator) :-
    forall(clause(kb_eval:term_goal(G, _), true),
           ( functor(G, N, A), functor(G1, N, A),
             assertion(clause(kb_eval:term_eval(G1, _, _), _)) )),
    forall(clause(kb_eval:term_eval(G, _, _), _),
           ( functor(G, N, A), functor(G1, N, A),
             assertion(clause(kb_eval:term_goal(G1, _), true)) )).
test(the_hook_clauses_are_indexed_by_functor) :-
    forall(clause(kb_eval:term_eval(G, _, _), _), assertion(nonvar(G))),
    forall(clause(kb_eval:term_goal(G, _), true), assertion(nonvar(G))).
test(the_core_loads_no_term_file) :-
    term_files(Files),
    forall(( member(T, Files),
             predicate_property(kb_eval:P, imported_from(T)) ),
           assertion(T-P == none)),
    module_property(kb_eval, file(File)),
    forall(( member(T, Files),
             module_property(T, file(TFile)),
             source_file_property(TFile, load_context(kb_eval, _, _)) ),
           assertion(File-T == none)).

%  The modules' contract: every exported predicate has a PlDoc mode line.

test(every_export_has_a_mode_line) :-
    module_property(kb_api, file(ApiFile)),
    file_directory_name(ApiFile, Dir),
    findall(M-Name/Arity,
            ( module_property(M, file(File)),
              file_directory_name(File, Dir),
              module_property(M, exports(Exports)),
              member(Name/Arity, Exports),
              \+ mode_line(File, Name, Arity) ),
            Undocumented),
    assertion(Undocumented == []).
test(every_module_has_a_header) :-
    module_property(kb_api, file(ApiFile)),
    file_directory_name(ApiFile, Dir),
    findall(M, ( module_property(M, file(File)),
                 file_directory_name(File, Dir),
                 read_file_to_string(File, Text, []),
                 \+ sub_string(Text, _, _, _, "/** <module> ") ),
            Missing),
    assertion(Missing == []).

mode_line(File, Name, Arity) :-
    read_file_to_string(File, Text, []),
    (   Arity =:= 0
    ->  format(string(Line), "%! ~w is ", [Name])
    ;   format(string(Line), "%! ~w(", [Name])
    ),
    sub_string(Text, _, _, _, Line),
    !.

:- end_tests(kb_eval).
