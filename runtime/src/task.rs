//! Task expressions: Boolean formulas over target-region names.
//!
//! A multi-goal scenario places up to [`MAX_REGIONS`] target regions, named by
//! single capital letters `A`, `B`, ... A *task* says which regions count as a
//! success. It is written as
//!
//! | syntax | meaning |
//! |---|---|
//! | `A` | region A |
//! | `A \| B` | union: A or B |
//! | `A & B` | intersection of two region sets |
//! | `!A` | complement with respect to the scenario's regions |
//! | `{A,B}` | set literal, the same as `A \| B` |
//! | `( ... )` | grouping |
//!
//! `!` binds tightest, then `&`, then `|`; binary operators group to the left.
//! Whitespace is ignored.
//!
//! A parsed [`TaskExpr`] has two readings:
//! * [`TaskExpr::regions`]: the set of regions it denotes, as a [`RegionSet`] bitmask;
//! * [`TaskExpr::evaluate`]: a fold over any value type through a caller-given
//!   [`TaskAlgebra`]. Region indicators use max / min / `1 - r`; World Value
//!   Functions compose Q-values with max / min / `SUP + INF - Q`.
//!
//! ```
//! use microvalue_runtime::task::{RegionSet, TaskExpr};
//!
//! let task: TaskExpr = "{A,B} & {B,C}".parse()?;
//! assert_eq!(task.regions(4), RegionSet::from_bits(0b0010)); // {B}
//! let not_a: TaskExpr = "!A".parse()?;
//! assert_eq!(not_a.regions(4), RegionSet::from_bits(0b1110)); // {B, C, D}
//! # Ok::<(), microvalue_runtime::task::ParseError>(())
//! ```
//!
//! The type is fixed-capacity (no allocation) and every constructor checks its
//! invariants, so evaluating a `TaskExpr` cannot fail or panic.
use core::fmt::{self, Write as _};
use core::str::FromStr;

/// Most regions a scenario can name (`A` to `Z`).
pub const MAX_REGIONS: usize = 26;
/// Most operators and region names in one expression (enough for the union of
/// all 26 regions: 26 names and 25 operators).
pub const MAX_NODES: usize = 64;
/// Deepest nesting of parentheses and `!` the parser accepts.
pub const MAX_DEPTH: usize = 16;
/// Longest canonical text of any expression (each node prints at most 3 characters
/// plus one pair of parentheses).
const MAX_TEXT: usize = MAX_NODES * 5;

/// A set of regions, bit `i` standing for the region with index `i` (`A` = 0).
///
/// ```
/// use microvalue_runtime::task::RegionSet;
/// let set = RegionSet::single(0).union(RegionSet::single(2));
/// assert!(set.contains(2) && !set.contains(1));
/// assert_eq!(set.len(), 2);
/// ```
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct RegionSet(u32);

impl RegionSet {
    /// The empty set.
    pub const EMPTY: Self = Self(0);

    /// The set from its bitmask (bits at and above [`MAX_REGIONS`] are dropped).
    pub const fn from_bits(bits: u32) -> Self {
        Self(bits & ((1 << MAX_REGIONS) - 1))
    }

    /// Every region of a scenario with `count` regions (`count` is capped at [`MAX_REGIONS`]).
    pub const fn all(count: usize) -> Self {
        let count = if count > MAX_REGIONS {
            MAX_REGIONS
        } else {
            count
        };
        Self((1u32 << count) - 1)
    }

    /// The set holding only region `index` (empty if `index >= MAX_REGIONS`).
    pub const fn single(index: usize) -> Self {
        if index < MAX_REGIONS {
            Self(1 << index)
        } else {
            Self(0)
        }
    }

    /// The bitmask.
    pub const fn bits(self) -> u32 {
        self.0
    }

    /// Whether region `index` is in the set.
    pub const fn contains(self, index: usize) -> bool {
        index < MAX_REGIONS && self.0 & (1 << index) != 0
    }

    /// Number of regions in the set.
    pub const fn len(self) -> usize {
        self.0.count_ones() as usize
    }

    /// Whether the set is empty.
    pub const fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// Union.
    pub const fn union(self, other: Self) -> Self {
        Self(self.0 | other.0)
    }

    /// Intersection.
    pub const fn intersection(self, other: Self) -> Self {
        Self(self.0 & other.0)
    }

    /// Complement within `universe`.
    pub const fn complement_in(self, universe: Self) -> Self {
        Self(universe.0 & !self.0)
    }
}

/// How a [`TaskExpr`] combines values: one method per syntactic form.
///
/// ```
/// use microvalue_runtime::task::{TaskAlgebra, TaskExpr};
///
/// /// Soft region indicators in [0, 1]: `|` is max, `&` is min, `!` is 1 - r.
/// struct Indicators([f32; 4]);
/// impl TaskAlgebra for Indicators {
///     type Value = f32;
///     fn leaf(&mut self, region: usize) -> f32 { self.0[region] }
///     fn or(&mut self, a: f32, b: f32) -> f32 { a.max(b) }
///     fn and(&mut self, a: f32, b: f32) -> f32 { a.min(b) }
///     fn not(&mut self, a: f32) -> f32 { 1.0 - a }
/// }
///
/// let task: TaskExpr = "(A | B) & !C".parse()?;
/// let value = task.evaluate(&mut Indicators([0.2, 0.9, 0.3, 0.0]));
/// assert_eq!(value, 0.7); // min(max(0.2, 0.9), 1 - 0.3)
/// # Ok::<(), microvalue_runtime::task::ParseError>(())
/// ```
pub trait TaskAlgebra {
    /// The values being combined.
    type Value;
    /// The value of region `region` (its index: `A` = 0).
    fn leaf(&mut self, region: usize) -> Self::Value;
    /// The value of `a | b`.
    fn or(&mut self, a: Self::Value, b: Self::Value) -> Self::Value;
    /// The value of `a & b`.
    fn and(&mut self, a: Self::Value, b: Self::Value) -> Self::Value;
    /// The value of `!a`.
    fn not(&mut self, a: Self::Value) -> Self::Value;
}

/// The set reading of a task: regions as bitmasks, `!` relative to `universe`.
#[derive(Clone, Copy, Debug)]
pub struct RegionAlgebra {
    /// Every region of the scenario.
    pub universe: RegionSet,
}

impl TaskAlgebra for RegionAlgebra {
    type Value = RegionSet;
    fn leaf(&mut self, region: usize) -> RegionSet {
        RegionSet::single(region)
    }
    fn or(&mut self, a: RegionSet, b: RegionSet) -> RegionSet {
        a.union(b)
    }
    fn and(&mut self, a: RegionSet, b: RegionSet) -> RegionSet {
        a.intersection(b)
    }
    fn not(&mut self, a: RegionSet) -> RegionSet {
        a.complement_in(self.universe)
    }
}

/// One node of an expression. Children always have smaller indices than their
/// parent (post-order), which the parser guarantees.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Node {
    Region(u8),
    Not(u8),
    And(u8, u8),
    Or(u8, u8),
}

/// A parsed task expression (see the [module docs](self) for the syntax).
///
/// Serialises as its canonical text (see [`fmt::Display`]), so it reads the
/// same in JSON, in postcard and on a command line.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TaskExpr {
    /// Post-order: the root is the last node.
    nodes: heapless::Vec<Node, MAX_NODES>,
}

impl TaskExpr {
    /// Parses `text`; the same as `text.parse()`.
    ///
    /// ```
    /// use microvalue_runtime::task::{ParseErrorKind, TaskExpr};
    /// let err = TaskExpr::parse("A & (B | c)").unwrap_err();
    /// assert_eq!(err.position, 9);
    /// assert_eq!(err.kind, ParseErrorKind::UnexpectedChar('c'));
    /// ```
    pub fn parse(text: &str) -> Result<Self, ParseError> {
        let mut parser = Parser {
            text: text.as_bytes(),
            pos: 0,
            depth: 0,
            nodes: heapless::Vec::new(),
        };
        parser.expression()?;
        parser.skip_space();
        if let Some(&c) = parser.text.get(parser.pos) {
            return Err(parser.error(ParseErrorKind::UnexpectedChar(char::from(c))));
        }
        Ok(Self {
            nodes: parser.nodes,
        })
    }

    /// A task that is satisfied by region `index` alone (`A` for 0).
    ///
    /// # Errors
    /// [`ParseErrorKind::UnknownRegion`] if `index >= MAX_REGIONS`.
    pub fn region(index: usize) -> Result<Self, ParseError> {
        let name = u8::try_from(index)
            .ok()
            .filter(|&i| usize::from(i) < MAX_REGIONS)
            .ok_or(ParseError {
                kind: ParseErrorKind::UnknownRegion,
                position: 0,
            })?;
        let mut nodes = heapless::Vec::new();
        // Capacity is MAX_NODES > 0, so one push cannot fail.
        let _ = nodes.push(Node::Region(name));
        Ok(Self { nodes })
    }

    /// Number of operators and region names.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// Always false: an expression has at least one region name.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// The regions the expression names, whether or not they survive the operators.
    ///
    /// ```
    /// use microvalue_runtime::task::{RegionSet, TaskExpr};
    /// let task: TaskExpr = "A & !C".parse()?;
    /// assert_eq!(task.mentioned(), RegionSet::from_bits(0b101));
    /// # Ok::<(), microvalue_runtime::task::ParseError>(())
    /// ```
    pub fn mentioned(&self) -> RegionSet {
        self.nodes
            .iter()
            .fold(RegionSet::EMPTY, |set, node| match node {
                Node::Region(r) => set.union(RegionSet::single(usize::from(*r))),
                _ => set,
            })
    }

    /// The set of regions the task denotes in a scenario of `region_count` regions.
    /// Regions named but beyond `region_count` denote nothing.
    pub fn regions(&self, region_count: usize) -> RegionSet {
        let universe = RegionSet::all(region_count);
        self.evaluate(&mut RegionAlgebra { universe })
            .intersection(universe)
    }

    /// Whether ending in region `index` satisfies the task.
    pub fn accepts(&self, index: usize, region_count: usize) -> bool {
        self.regions(region_count).contains(index)
    }

    /// Folds the expression with `algebra`, bottom-up.
    pub fn evaluate<A: TaskAlgebra>(&self, algebra: &mut A) -> A::Value {
        self.evaluate_node(self.nodes.len() - 1, algebra)
    }

    // Node indices come only from the parser (or `region`), which keeps them in
    // range and post-ordered, so indexing here cannot fail on any input.
    #[allow(clippy::indexing_slicing)]
    fn evaluate_node<A: TaskAlgebra>(&self, index: usize, algebra: &mut A) -> A::Value {
        // Indices are in range and strictly decreasing towards the leaves by
        // construction (post-order), so this recursion terminates and never
        // indexes out of bounds.
        match self.nodes[index] {
            Node::Region(r) => algebra.leaf(usize::from(r)),
            Node::Not(a) => {
                let a = self.evaluate_node(usize::from(a), algebra);
                algebra.not(a)
            }
            Node::And(a, b) => {
                let a = self.evaluate_node(usize::from(a), algebra);
                let b = self.evaluate_node(usize::from(b), algebra);
                algebra.and(a, b)
            }
            Node::Or(a, b) => {
                let a = self.evaluate_node(usize::from(a), algebra);
                let b = self.evaluate_node(usize::from(b), algebra);
                algebra.or(a, b)
            }
        }
    }

    // Same invariant as `evaluate_node`.
    #[allow(clippy::indexing_slicing)]
    fn write_node(&self, index: usize, f: &mut dyn fmt::Write) -> fmt::Result {
        let node = self.nodes[index];
        let precedence = node_precedence(node);
        match node {
            Node::Region(r) => f.write_char(char::from(b'A' + r)),
            Node::Not(a) => {
                f.write_char('!')?;
                self.write_child(a, |inner| inner < precedence, f)
            }
            Node::And(a, b) | Node::Or(a, b) => {
                self.write_child(a, |left| left < precedence, f)?;
                f.write_str(if matches!(node, Node::And(..)) {
                    " & "
                } else {
                    " | "
                })?;
                // Binary operators group to the left: a right operand of the same
                // precedence needs parentheses to keep its shape.
                self.write_child(b, |right| right <= precedence, f)
            }
        }
    }

    // Same invariant as `evaluate_node`.
    #[allow(clippy::indexing_slicing)]
    fn write_child(
        &self,
        child: u8,
        parenthesise: impl Fn(u8) -> bool,
        f: &mut dyn fmt::Write,
    ) -> fmt::Result {
        let index = usize::from(child);
        if parenthesise(node_precedence(self.nodes[index])) {
            f.write_char('(')?;
            self.write_node(index, f)?;
            f.write_char(')')
        } else {
            self.write_node(index, f)
        }
    }
}

fn node_precedence(node: Node) -> u8 {
    match node {
        Node::Or(..) => 1,
        Node::And(..) => 2,
        Node::Not(_) => 3,
        Node::Region(_) => 4,
    }
}

impl fmt::Display for TaskExpr {
    /// The canonical text: spaces around binary operators, the fewest parentheses
    /// that keep the tree's shape. Parsing it gives back an equal expression.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.write_node(self.nodes.len() - 1, f)
    }
}

impl FromStr for TaskExpr {
    type Err = ParseError;
    fn from_str(text: &str) -> Result<Self, ParseError> {
        Self::parse(text)
    }
}

impl serde::Serialize for TaskExpr {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut text = heapless::String::<MAX_TEXT>::new();
        write!(text, "{self}").map_err(|_| serde::ser::Error::custom("task text too long"))?;
        serializer.serialize_str(&text)
    }
}

impl<'de> serde::Deserialize<'de> for TaskExpr {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct TextVisitor;
        impl serde::de::Visitor<'_> for TextVisitor {
            type Value = TaskExpr;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a task expression such as \"A | B\"")
            }
            fn visit_str<E: serde::de::Error>(self, text: &str) -> Result<TaskExpr, E> {
                TaskExpr::parse(text).map_err(E::custom)
            }
        }
        deserializer.deserialize_str(TextVisitor)
    }
}

/// What went wrong while parsing a task expression.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum ParseErrorKind {
    /// The text ended where a region name, `!`, `(` or `{` was expected.
    UnexpectedEnd,
    /// This character cannot stand here (region names are capital letters).
    UnexpectedChar(char),
    /// A `(` or `{` was not closed.
    Unclosed,
    /// A set literal `{}` has no region in it.
    EmptySet,
    /// More than [`MAX_NODES`] operators and region names.
    TooLong,
    /// Parentheses and `!` nest deeper than [`MAX_DEPTH`].
    TooDeep,
    /// A region index beyond `Z`.
    UnknownRegion,
}

/// A task expression that failed to parse, with the byte offset of the problem.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ParseError {
    /// What went wrong.
    pub kind: ParseErrorKind,
    /// Byte offset in the text where it went wrong.
    pub position: usize,
}

impl fmt::Display for ParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let at = self.position;
        match self.kind {
            ParseErrorKind::UnexpectedEnd => write!(
                f,
                "task ends early at byte {at}: expected a region name (A-Z), `!`, `(` or `{{`"
            ),
            ParseErrorKind::UnexpectedChar(c) => write!(
                f,
                "unexpected {c:?} at byte {at} of the task: regions are capital letters A-Z, \
                 operators are | & ! and groups use ( ) or {{A,B}}"
            ),
            ParseErrorKind::Unclosed => {
                write!(
                    f,
                    "bracket opened before byte {at} of the task is not closed"
                )
            }
            ParseErrorKind::EmptySet => write!(f, "empty set literal at byte {at} of the task"),
            ParseErrorKind::TooLong => write!(
                f,
                "task too long at byte {at}: at most {MAX_NODES} regions and operators"
            ),
            ParseErrorKind::TooDeep => write!(
                f,
                "task nests too deep at byte {at}: at most {MAX_DEPTH} levels of ( and !"
            ),
            ParseErrorKind::UnknownRegion => {
                write!(f, "region index beyond Z ({MAX_REGIONS} regions at most)")
            }
        }
    }
}

impl core::error::Error for ParseError {}

/// Recursive-descent parser writing nodes in post-order.
struct Parser<'t> {
    text: &'t [u8],
    pos: usize,
    depth: usize,
    nodes: heapless::Vec<Node, MAX_NODES>,
}

impl Parser<'_> {
    fn error(&self, kind: ParseErrorKind) -> ParseError {
        ParseError {
            kind,
            position: self.pos,
        }
    }

    fn skip_space(&mut self) {
        while self
            .text
            .get(self.pos)
            .is_some_and(|c| c.is_ascii_whitespace())
        {
            self.pos += 1;
        }
    }

    fn peek(&mut self) -> Option<u8> {
        self.skip_space();
        self.text.get(self.pos).copied()
    }

    /// Appends a node and returns its index.
    fn push(&mut self, node: Node) -> Result<u8, ParseError> {
        let index = self.nodes.len() as u8;
        self.nodes
            .push(node)
            .map_err(|_| self.error(ParseErrorKind::TooLong))?;
        Ok(index)
    }

    fn enter(&mut self) -> Result<(), ParseError> {
        self.depth += 1;
        if self.depth > MAX_DEPTH {
            return Err(self.error(ParseErrorKind::TooDeep));
        }
        Ok(())
    }

    /// expression := conjunction ('|' conjunction)*
    fn expression(&mut self) -> Result<u8, ParseError> {
        let mut left = self.conjunction()?;
        while self.peek() == Some(b'|') {
            self.pos += 1;
            let right = self.conjunction()?;
            left = self.push(Node::Or(left, right))?;
        }
        Ok(left)
    }

    /// conjunction := unary ('&' unary)*
    fn conjunction(&mut self) -> Result<u8, ParseError> {
        let mut left = self.unary()?;
        while self.peek() == Some(b'&') {
            self.pos += 1;
            let right = self.unary()?;
            left = self.push(Node::And(left, right))?;
        }
        Ok(left)
    }

    /// unary := '!' unary | region | '(' expression ')' | '{' region (',' region)* '}'
    fn unary(&mut self) -> Result<u8, ParseError> {
        match self.peek() {
            None => Err(self.error(ParseErrorKind::UnexpectedEnd)),
            Some(b'!') => {
                self.enter()?;
                self.pos += 1;
                let operand = self.unary()?;
                self.depth -= 1;
                self.push(Node::Not(operand))
            }
            Some(b'(') => {
                self.enter()?;
                self.pos += 1;
                let inner = self.expression()?;
                match self.peek() {
                    Some(b')') => self.pos += 1,
                    Some(c) => {
                        return Err(self.error(ParseErrorKind::UnexpectedChar(char::from(c))))
                    }
                    None => return Err(self.error(ParseErrorKind::Unclosed)),
                }
                self.depth -= 1;
                Ok(inner)
            }
            Some(b'{') => {
                self.pos += 1;
                if self.peek() == Some(b'}') {
                    return Err(self.error(ParseErrorKind::EmptySet));
                }
                let mut set = self.region()?;
                loop {
                    match self.peek() {
                        Some(b',') => {
                            self.pos += 1;
                            let next = self.region()?;
                            set = self.push(Node::Or(set, next))?;
                        }
                        Some(b'}') => {
                            self.pos += 1;
                            return Ok(set);
                        }
                        Some(c) => {
                            return Err(self.error(ParseErrorKind::UnexpectedChar(char::from(c))))
                        }
                        None => return Err(self.error(ParseErrorKind::Unclosed)),
                    }
                }
            }
            Some(_) => self.region(),
        }
    }

    /// region := 'A'..='Z'
    fn region(&mut self) -> Result<u8, ParseError> {
        match self.peek() {
            Some(c @ b'A'..=b'Z') => {
                self.pos += 1;
                self.push(Node::Region(c - b'A'))
            }
            Some(_) => {
                // Report the whole (possibly multi-byte) character.
                let rest = self
                    .text
                    .get(self.pos..)
                    .and_then(|rest| core::str::from_utf8(rest).ok())
                    .unwrap_or("");
                let c = rest.chars().next().unwrap_or(char::REPLACEMENT_CHARACTER);
                Err(self.error(ParseErrorKind::UnexpectedChar(c)))
            }
            None => Err(self.error(ParseErrorKind::UnexpectedEnd)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn set(text: &str, count: usize) -> u32 {
        TaskExpr::parse(text).unwrap().regions(count).bits()
    }

    #[test]
    fn test_parse_and_semantics() {
        assert_eq!(set("A", 4), 0b0001);
        assert_eq!(set("A|B", 4), 0b0011);
        assert_eq!(set("{A,B} & {B,C}", 4), 0b0010);
        assert_eq!(set("!A", 4), 0b1110);
        assert_eq!(set("!(A | B) & !C", 4), 0b1000);
        assert_eq!(set("!!D", 4), 0b1000);
        assert_eq!(set("A & B", 4), 0);
        assert_eq!(set("  ( A )  ", 4), 1);
        // Regions beyond the scenario denote nothing, even under `!`.
        assert_eq!(set("E", 4), 0);
        assert_eq!(set("!E", 4), 0b1111);
    }

    #[test]
    fn test_precedence() {
        // `!` over `&` over `|`.
        assert_eq!(set("A | B & C", 4), set("A | (B & C)", 4));
        assert_eq!(set("!A & B", 4), 0b0010);
        assert_eq!(set("!A | B", 4), 0b1110);
    }

    #[test]
    fn test_errors_carry_position() {
        let cases = [
            ("", 0, ParseErrorKind::UnexpectedEnd),
            ("A |", 3, ParseErrorKind::UnexpectedEnd),
            ("A B", 2, ParseErrorKind::UnexpectedChar('B')),
            ("a", 0, ParseErrorKind::UnexpectedChar('a')),
            ("(A | B", 6, ParseErrorKind::Unclosed),
            ("{A, B", 5, ParseErrorKind::Unclosed),
            ("{}", 1, ParseErrorKind::EmptySet),
            ("{A, !B}", 4, ParseErrorKind::UnexpectedChar('!')),
            ("A & é", 4, ParseErrorKind::UnexpectedChar('é')),
            ("(A]", 2, ParseErrorKind::UnexpectedChar(']')),
        ];
        for (text, position, kind) in cases {
            assert_eq!(
                TaskExpr::parse(text),
                Err(ParseError { kind, position }),
                "{text:?}"
            );
        }
    }

    #[test]
    fn test_capacity_limits() {
        let deep = "(".repeat(MAX_DEPTH + 1) + "A" + &")".repeat(MAX_DEPTH + 1);
        assert_eq!(
            TaskExpr::parse(&deep).unwrap_err().kind,
            ParseErrorKind::TooDeep
        );
        let long = ["A"; MAX_NODES].join("|");
        assert_eq!(
            TaskExpr::parse(&long).unwrap_err().kind,
            ParseErrorKind::TooLong
        );
        let every_region: Vec<String> = (b'A'..=b'Z').map(|c| char::from(c).to_string()).collect();
        let all = TaskExpr::parse(&every_region.join("|")).unwrap();
        assert_eq!(all.regions(MAX_REGIONS), RegionSet::all(MAX_REGIONS));
    }

    #[test]
    fn test_display_canonical() {
        for (text, canonical) in [
            ("A|B", "A | B"),
            ("{A,B,C}", "A | B | C"),
            ("A|(B|C)", "A | (B | C)"),
            ("(A|B)&!C", "(A | B) & !C"),
            ("!(A&B)", "!(A & B)"),
            ("A&B|C", "A & B | C"),
        ] {
            assert_eq!(TaskExpr::parse(text).unwrap().to_string(), canonical);
        }
    }

    #[test]
    fn test_serde_postcard_golden() {
        let task = TaskExpr::parse("A|B").unwrap();
        let mut buf = [0u8; 16];
        let bytes = postcard::to_slice(&task, &mut buf).unwrap();
        assert_eq!(bytes, &[5, b'A', b' ', b'|', b' ', b'B']);
        let back: TaskExpr = postcard::from_bytes(bytes).unwrap();
        assert_eq!(back, task);
        assert!(postcard::from_bytes::<TaskExpr>(&[2, b'A', b'a']).is_err());
    }

    /// Boolean membership of one region: the reference semantics.
    struct Member(usize);
    impl TaskAlgebra for Member {
        type Value = bool;
        fn leaf(&mut self, region: usize) -> bool {
            region == self.0
        }
        fn or(&mut self, a: bool, b: bool) -> bool {
            a || b
        }
        fn and(&mut self, a: bool, b: bool) -> bool {
            a && b
        }
        fn not(&mut self, a: bool) -> bool {
            !a
        }
    }

    /// Region indicators of one point, combined as the DVF does.
    struct Indicator(usize);
    impl TaskAlgebra for Indicator {
        type Value = f32;
        fn leaf(&mut self, region: usize) -> f32 {
            f32::from(u8::from(region == self.0))
        }
        fn or(&mut self, a: f32, b: f32) -> f32 {
            a.max(b)
        }
        fn and(&mut self, a: f32, b: f32) -> f32 {
            a.min(b)
        }
        fn not(&mut self, a: f32) -> f32 {
            1.0 - a
        }
    }

    fn arb_task() -> impl Strategy<Value = String> {
        let leaf = (0u8..6).prop_map(|r| char::from(b'A' + r).to_string());
        leaf.prop_recursive(4, 24, 2, |inner| {
            prop_oneof![
                inner.clone().prop_map(|a| format!("!{a}")),
                (inner.clone(), inner.clone()).prop_map(|(a, b)| format!("({a} & {b})")),
                (inner.clone(), inner.clone()).prop_map(|(a, b)| format!("({a}|{b})")),
                (0u8..6, 0u8..6).prop_map(|(a, b)| format!(
                    "{{{},{}}}",
                    char::from(b'A' + a),
                    char::from(b'A' + b)
                )),
            ]
        })
    }

    proptest! {
        #[test]
        fn prop_display_parse_round_trip(text in arb_task()) {
            let task = TaskExpr::parse(&text).unwrap();
            prop_assert_eq!(TaskExpr::parse(&task.to_string()).unwrap(), task);
        }

        #[test]
        fn prop_set_reading_matches_membership(text in arb_task(), count in 1usize..7) {
            let task = TaskExpr::parse(&text).unwrap();
            let regions = task.regions(count);
            for r in 0..count {
                prop_assert_eq!(regions.contains(r), task.evaluate(&mut Member(r)));
                let indicator = task.evaluate(&mut Indicator(r));
                prop_assert_eq!(indicator, f32::from(u8::from(regions.contains(r))));
            }
        }

        #[test]
        fn prop_de_morgan(a in arb_task(), b in arb_task(), count in 1usize..7) {
            let lhs = TaskExpr::parse(&format!("!(({a}) | ({b}))")).unwrap();
            let rhs = TaskExpr::parse(&format!("!({a}) & !({b})")).unwrap();
            prop_assert_eq!(lhs.regions(count), rhs.regions(count));
        }

        #[test]
        fn prop_parse_never_panics(text in "\\PC{0,40}") {
            if let Err(e) = TaskExpr::parse(&text) {
                prop_assert!(e.position <= text.len());
            }
        }
    }
}
