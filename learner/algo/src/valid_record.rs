//! Transition records checked once, by type: `ReplayBuffer::validate` (one record) and
//! `ReplayBuffer::validate_all` (a whole batch) are the only ways to make them, so the replay
//! stores them without checking again.

/// One transition record that `ReplayBuffer::validate` accepted.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ValidRecord<'a>(&'a [f32]);

impl<'a> ValidRecord<'a> {
    /// A record the replay's validation has just accepted.
    pub(crate) fn checked(values: &'a [f32]) -> Self {
        ValidRecord(values)
    }

    pub fn values(&self) -> &'a [f32] {
        self.0
    }
}

/// Whole records that `ReplayBuffer::validate_all` accepted.
#[derive(Clone, Copy, Debug)]
pub struct ValidRecords<'a> {
    records: &'a [f32],
    /// Values per record.
    n: usize,
}

impl<'a> ValidRecords<'a> {
    /// Records of `n` values each that the replay's validation has just accepted.
    pub(crate) fn checked(records: &'a [f32], n: usize) -> Self {
        ValidRecords { records, n }
    }

    pub fn iter(&self) -> impl Iterator<Item = ValidRecord<'a>> {
        self.records.chunks_exact(self.n).map(ValidRecord)
    }

    /// All the records' values, back to back.
    pub fn values(&self) -> &'a [f32] {
        self.records
    }
}

/// Valid records kept beyond the sample they came in: the rest of a batch that an iteration's
/// end cut in two, stored once the loop has closed that iteration. A copy of checked records
/// is still checked, so they stay valid by type; the buffer keeps its capacity, so holding
/// allocates only the first time.
#[derive(Debug, Default)]
pub struct HeldRecords {
    values: Vec<f32>,
    /// Values per record.
    n: usize,
    /// Records handed out so far.
    taken: usize,
}

impl HeldRecords {
    /// Holds `records` from record `from` on, in place of whatever was held.
    pub fn hold(&mut self, records: ValidRecords<'_>, from: usize) {
        self.values.clear();
        self.values
            .extend_from_slice(&records.records[from * records.n..]);
        self.n = records.n;
        self.taken = 0;
    }

    /// The next held record, oldest first.
    pub fn next_record(&mut self) -> Option<ValidRecord<'_>> {
        let start = self.taken * self.n;
        if start >= self.values.len() {
            return None;
        }
        self.taken += 1;
        Some(ValidRecord(&self.values[start..start + self.n]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn held_records_hand_out_the_rest_of_a_batch_in_order() {
        let values = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        let records = ValidRecords::checked(&values, 2);
        let mut held = HeldRecords::default();
        assert!(held.next_record().is_none());
        held.hold(records, 1);
        assert_eq!(held.next_record().unwrap().values(), [3.0, 4.0]);
        assert_eq!(held.next_record().unwrap().values(), [5.0, 6.0]);
        assert!(held.next_record().is_none());
        held.hold(records, 3);
        assert!(held.next_record().is_none());
    }
}
