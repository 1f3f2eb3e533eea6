/**
 * A tree-sitter grammar for RPL, written from compiler/src/grammar.lalrpop
 * (the compiler's grammar is the contract; this one is for editors:
 * highlighting, folding, structural selection). Tested against every
 * program of the repository by editors/tree-sitter-rpl/tests.
 */

const PREC = {
  or: 1,
  and: 2,
  compare: 3,
  add: 4,
  mul: 5,
  unary: 6,
  postfix: 7,
};

const commaSep = (rule) => optional(seq(rule, repeat(seq(',', rule)), optional(',')));

module.exports = grammar({
  name: 'rpl',

  extras: ($) => [/\s/, $.line_comment, $.block_comment],

  word: ($) => $.identifier,

  conflicts: ($) => [
    [$._atom, $.record],
  ],

  rules: {
    program: ($) => repeat($._item),

    _item: ($) =>
      choice(
        $.import,
        $.type_declaration,
        $.enum_declaration,
        $.sensor_declaration,
        $.extern_declaration,
        $.resource_declaration,
        $.global_declaration,
        $.function_declaration,
        $.event_declaration,
        $.behaviour_declaration,
        $.rule,
      ),

    import: ($) => seq('import', field('path', $.string), ';'),

    type_declaration: ($) =>
      seq('type', field('name', $.identifier), '=', '{', commaSep($.parameter), '}', optional(';')),

    enum_declaration: ($) =>
      seq('enum', field('name', $.identifier), '{', commaSep($.identifier), '}'),

    sensor_declaration: ($) => seq('sensor', commaSep($.parameter), ';'),

    extern_declaration: ($) =>
      seq(
        'extern',
        optional('async'),
        'fn',
        field('name', $.identifier),
        $.parameters,
        optional($.return_type),
        ';',
      ),

    resource_declaration: ($) => seq('resource', commaSep($.identifier), ';'),

    global_declaration: ($) =>
      seq(
        choice('var', 'const'),
        field('name', $.identifier),
        optional(seq(':', $._type)),
        '=',
        $._expression,
        ';',
      ),

    function_declaration: ($) =>
      seq('fn', field('name', $.identifier), $.parameters, optional($.return_type), $.block),

    event_declaration: ($) =>
      seq(
        $.event_name,
        optional(seq('[', commaSep($.input_parameter), ']')),
        optional($.parameters),
        choice(
          $.block,
          seq('every', $.duration, optional(seq('from', $.time_of_day)), ';'),
          seq('at', $.time_of_day, ';'),
          ';',
        ),
      ),

    behaviour_declaration: ($) =>
      seq(
        $.behaviour_name,
        optional(seq('[', field('instances', $.integer), ']')),
        optional($.parameters),
        optional(seq('uses', commaSep($.identifier))),
        $.block,
        repeat($.hook),
      ),

    hook: ($) => seq('on', choice('suspend', 'resume', 'quit'), $.block),

    rule: ($) =>
      seq('#', optional(seq('(', repeat(choice($.relation, $.policy)), ')')), $.handler),

    // `queue(64)`, `latest`, `parallel(8)`: a name the compiler checks.
    policy: ($) =>
      seq(field('name', $.identifier), optional(seq('(', $.integer, ')')), optional(',')),

    relation: ($) =>
      seq(choice('<', '>', '>>'), '(', commaSep($._event_ref), ')', optional(',')),

    _event_ref: ($) => choice($.event_name, alias($.identifier, $.event_ref)),

    handler: ($) =>
      seq(
        $.event_name,
        optional(seq('(', commaSep($.identifier), ')')),
        optional(seq('when', $._expression)),
        $.block,
      ),

    event_name: ($) => seq('@', field('name', $.identifier)),
    behaviour_name: ($) => seq('$', field('name', $.identifier)),

    parameters: ($) => seq('(', commaSep($.parameter), ')'),
    parameter: ($) => seq(field('name', $.identifier), ':', $._type),
    input_parameter: ($) => seq(field('name', $.identifier), optional(seq(':', $._type))),
    return_type: ($) => seq('->', $._type),

    _type: ($) => choice(alias($.identifier, $.type_name), $.list_type, $.map_type),
    list_type: ($) => seq('[', $._type, ';', $._expression, ']'),
    map_type: ($) => seq('{', $._type, ':', $._type, ';', $._expression, '}'),

    block: ($) => seq('{', repeat($._statement), '}'),

    _statement: ($) =>
      choice(
        $.let_statement,
        $.assignment,
        $.expression_statement,
        $.if_statement,
        $.while_statement,
        $.loop_statement,
        $.for_statement,
        $.match_statement,
        $.break_statement,
        $.continue_statement,
        $.return_statement,
        $.wait_statement,
        $.emit_statement,
        $.fire_statement,
        $.when_statement,
        $.behaviour_operation,
        $.handler,
      ),

    let_statement: ($) =>
      seq('let', field('name', $.identifier), optional(seq(':', $._type)), '=', $._expression, ';'),

    assignment: ($) =>
      seq($._postfix, choice('=', '+=', '-=', '*=', '/='), $._expression, ';'),

    expression_statement: ($) => seq($._expression, ';'),

    if_statement: ($) =>
      seq(
        'if',
        $._expression,
        $.block,
        repeat(seq('else', 'if', $._expression, $.block)),
        optional(seq('else', $.block)),
      ),

    while_statement: ($) => seq('while', $._expression, $.block),
    loop_statement: ($) => seq('loop', $.block),
    for_statement: ($) =>
      seq(
        'for',
        choice(
          field('variable', $.identifier),
          seq('(', field('index', $.identifier), ',', field('variable', $.identifier), ')'),
        ),
        'in',
        choice(seq($._expression, '..', $._expression), $._expression),
        $.block,
      ),

    match_statement: ($) => seq('match', $._expression, '{', repeat($.match_arm), '}'),
    match_arm: ($) => seq($.pattern, repeat(seq('|', $.pattern)), '=>', $.block, optional(',')),
    pattern: ($) => choice(seq($.identifier, '::', $.identifier), $.identifier),

    break_statement: (_) => seq('break', ';'),
    continue_statement: (_) => seq('continue', ';'),
    return_statement: ($) => seq('return', optional($._expression), ';'),

    wait_statement: ($) =>
      seq(
        'wait',
        choice(
          seq('until', $._expression, optional(seq('or', $._expression))),
          $._expression,
        ),
        ';',
      ),

    emit_statement: ($) => seq('emit', $._event_ref, optional($.arguments), ';'),
    fire_statement: ($) => seq('fire', $.arguments, ';'),
    when_statement: ($) => seq('when', $._expression, $.block),

    behaviour_operation: ($) =>
      seq(
        choice('join', 'suspend', 'resume', 'quit', 'restart'),
        $.behaviour_name,
        optional(seq('[', field('instance', $._expression), ']')),
        optional($.arguments),
        ';',
      ),

    arguments: ($) => seq('(', commaSep($._expression), ')'),

    _expression: ($) => choice($.binary_expression, $.unary_expression, $._postfix),

    binary_expression: ($) => {
      const table = [
        [PREC.or, '||'],
        [PREC.and, '&&'],
        [PREC.add, choice('+', '-')],
        [PREC.mul, choice('*', '/', '%')],
      ];
      return choice(
        ...table.map(([p, op]) =>
          prec.left(p, seq(field('left', $._expression), field('operator', op), field('right', $._expression))),
        ),
        // The compiler refuses a chain (`a < b < c`); an editor's tree
        // takes it, left to right.
        prec.left(
          PREC.compare,
          seq(
            field('left', $._expression),
            field('operator', choice('==', '!=', '<', '<=', '>', '>=')),
            field('right', $._expression),
          ),
        ),
      );
    },

    unary_expression: ($) => prec(PREC.unary, seq(choice('-', '!'), $._expression)),

    _postfix: ($) =>
      choice($.field_expression, $.method_call, $.index_expression, $.within_expression, $._atom),

    field_expression: ($) => prec(PREC.postfix, seq($._postfix, '.', field('field', $.identifier))),
    method_call: ($) =>
      prec(PREC.postfix + 1, seq($._postfix, '.', field('method', $.identifier), $.arguments)),
    index_expression: ($) => prec(PREC.postfix, seq($._postfix, '[', $._expression, ']')),

    within_expression: ($) =>
      seq($.call, 'within', $._atom, optional(seq('else', $._atom))),

    _atom: ($) =>
      choice(
        $.integer,
        $.float,
        $.duration,
        $.time_of_day,
        $.string,
        $.boolean,
        $.identifier,
        $.call,
        $.record,
        $.variant,
        $.list,
        $.empty_map,
        $.parenthesized,
      ),

    call: ($) => seq(field('function', $.identifier), $.arguments),
    record: ($) => seq(field('type', $.identifier), '{', commaSep($.field_init), '}'),
    field_init: ($) => seq(field('name', $.identifier), ':', $._expression),
    variant: ($) => seq(field('enum', $.identifier), '::', field('variant', $.identifier)),
    list: ($) => seq('[', commaSep($._expression), ']'),
    empty_map: (_) => seq('{', '}'),
    parenthesized: ($) => seq('(', $._expression, ')'),

    boolean: (_) => choice('true', 'false'),
    integer: (_) => /[0-9][0-9_]*/,
    float: (_) =>
      token(choice(/[0-9][0-9_]*\.[0-9][0-9_]*([eE][+-]?[0-9]+)?/, /[0-9][0-9_]*[eE][+-]?[0-9]+/)),
    duration: (_) =>
      token(
        /[0-9][0-9_]*(\.[0-9][0-9_]*)?(us|ms|s|min|h)([0-9][0-9_]*(\.[0-9][0-9_]*)?(us|ms|s|min|h))*/,
      ),
    time_of_day: (_) => token(prec(1, /[0-9][0-9]:[0-9][0-9](:[0-9][0-9])?/)),
    string: ($) => seq('"', repeat(choice($.string_content, $.escape_sequence, $.placeholder)), token.immediate('"')),
    string_content: (_) => token.immediate(prec(1, /[^"\\\n{}]+/)),
    escape_sequence: (_) => token.immediate(/\\[^\n]/),
    placeholder: (_) => token.immediate(/\{(:\.[0-9]+)?\}|\{|\}/),

    identifier: (_) => /[A-Za-z_][A-Za-z0-9_]*/,
    line_comment: (_) => token(seq('//', /[^\n]*/)),
    block_comment: (_) => token(seq('/*', /[^*]*\*+([^/*][^*]*\*+)*/, '/')),
  },
});
