/*  Tests of kb_syntax.pl: reading query text.
*/
:- use_module(library(plunit)).
:- use_module(library(lists)).
:- use_module(library(apply)).
:- use_module(library(yall)).
:- use_module(kb_syntax).

:- begin_tests(kb_syntax).

%  outcome(+Text, -Outcome): what read_query/3 makes of Text, the term and
%  bindings, or the error with where it was found.

outcome(Text, Outcome) :-
    catch(( read_query(Text, Term, Bindings), Outcome = read(Term, Bindings) ),
          error(Formal, Context),
          error_outcome(Formal, Context, Outcome)).

error_outcome(Formal, stream(_, Line, LinePos, CharNo), error(Formal, Line, LinePos, CharNo)) :- !.
error_outcome(Formal, _, error(Formal)).

%  positioned_outcome(+Text, -Outcome): as read_query/3 read every text
%  before a text without a dot was read without term positions: the
%  first term with its positions, taken when only layout follows it, else
%  the stream.

positioned_outcome(Text, Outcome) :-
    catch(( read_options(Vars0, Options),
            string_length(Text, Length),
            (   kb_syntax:read_first_term(Text, Length, Options, Term0)
            ->  Term = Term0, Vars = Vars0
            ;   kb_syntax:read_query_clause(Text, Term, Vars)
            ),
            exclude([Name=_]>>sub_atom(Name, 0, 1, _, '_'), Vars, Bindings),
            Outcome = read(Term, Bindings) ),
          error(Formal, Context),
          error_outcome(Formal, Context, Outcome)).

texts([ "triple(ex:s12, ex:p0, X)",
        "triple(ex:s12, ex:p0, ex:o120)",
        "triple('http://example.org/s1', 'http://example.org/p0', X)",
        "triple(ex:s1, P, O), triple(O, P, _Y)",
        "X = 1.5",
        "X = 0'.",
        "X = \"a. b\"",
        "X = 'a. b'",
        "a.",
        "a. ",
        "a .",
        "a.\n",
        "a % comment",
        "a % comment. with a full stop",
        "triple('http://example.org/s1', p, X) % comment",
        "a /* c */",
        "a. % comment",
        "a. b",
        "a. b.",
        "a.b",
        "ex:s1",
        "triple(a, p",
        "triple(a, p, b))",
        "triple(a p b)",
        "triple(a, p, 'unterminated)",
        "",
        "   \n\t ",
        "end_of_file",
        "foo(",
        "a :- b",
        "[a|b]",
        "{a, b}",
        "X = \"str\"",
        "kb_call(triple(S, rdf:type, C), [1, 2]) during [1, 2]"
      ]).

test(a_text_reads_as_with_its_positions, [forall((texts(Ts), member(Text, Ts)))]) :-
    outcome(Text, Outcome),
    positioned_outcome(Text, Positioned),
    assertion(Outcome =@= Positioned).

test(a_text_of_prefixed_names_reads_without_a_full_stop) :-
    read_query("triple(ex:s12, ex:p0, X)", Term, Bindings),
    assertion(Term =@= triple(ex:s12, ex:p0, _)),
    Term = triple(_, _, V),
    assertion(Bindings == ['X'=V]).

test(a_syntax_error_says_where) :-
    outcome("triple(ex:a ex:b, X)", Outcome),
    assertion(Outcome = error(syntax_error(operator_expected), 1, 12, 11)).

test(a_full_stop_inside_a_text_of_no_iri_is_more_than_one_term) :-
    outcome("triple(ex:a, ex:p, X). halt", Outcome),
    assertion(Outcome = error(syntax_error(more_than_one_term), _, _, _)).

test(a_text_of_layout_only_is_a_syntax_error, [forall(member(Text, ["", " ", "end_of_file"]))]) :-
    outcome(Text, Outcome),
    assertion(Outcome = error(syntax_error(_), _, _, _)).

:- end_tests(kb_syntax).
