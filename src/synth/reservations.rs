//! Junction reservations: who holds which connector lane or crosswalk half, and which
//! conflicting resources must be clear before another is granted.

/// Who holds a reservation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Holder {
    Driver(usize),
    Walker(usize),
}

/// A resource's conflict with resource `with`, whose users are out of the way once their rear
/// is `clear` along it (infinite for crosswalks: until the walker releases it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Conflict {
    pub with: usize,
    pub clear: f64,
}

#[derive(Debug, Clone, Copy)]
struct Hold {
    holder: Holder,
    /// How far along the resource the holder's rear is (-inf until it enters).
    progress: f64,
}

/// Who holds which junction resource (connector lanes and crosswalk halves). A resource may
/// have several holders (vehicles following each other through); it is granted only while
/// every holder of a conflicting resource is either not there or already clear of the conflict.
#[derive(Debug, Clone)]
pub(crate) struct Reservations<'a> {
    conflicts: &'a [Vec<Conflict>],
    holds: Vec<Vec<Hold>>,
}

impl<'a> Reservations<'a> {
    pub fn new(conflicts: &'a [Vec<Conflict>]) -> Self {
        Self {
            conflicts,
            holds: vec![Vec::new(); conflicts.len()],
        }
    }

    pub fn is_free(&self, resource: usize) -> bool {
        self.conflicts[resource].iter().all(|conflict| {
            self.holds[conflict.with]
                .iter()
                .all(|hold| hold.progress > conflict.clear)
        })
    }

    pub fn try_acquire(&mut self, resource: usize, holder: Holder) -> bool {
        let free = self.is_free(resource);
        if free {
            self.holds[resource].push(Hold {
                holder,
                progress: f64::NEG_INFINITY,
            });
        }
        free
    }

    /// Records how far along `resource` the rear of `holder` has got.
    pub fn advance(&mut self, resource: usize, holder: Holder, progress: f64) {
        for hold in self.holds[resource]
            .iter_mut()
            .filter(|h| h.holder == holder)
        {
            hold.progress = progress;
        }
    }

    pub fn release(&mut self, resource: usize, holder: Holder) {
        self.holds[resource].retain(|h| h.holder != holder);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reservations_wait_for_conflicting_holders_to_clear() {
        // 0 and 1 cross; users of 0 are clear of 1 after 5 m, users of 1 clear of 0 after 3 m.
        let conflicts = vec![
            vec![Conflict {
                with: 1,
                clear: 3.0,
            }],
            vec![Conflict {
                with: 0,
                clear: 5.0,
            }],
            vec![],
        ];
        let mut reservations = Reservations::new(&conflicts);
        let (first, second, third) = (Holder::Driver(0), Holder::Driver(1), Holder::Walker(0));
        assert!(reservations.try_acquire(0, first));
        assert!(
            reservations.try_acquire(0, second),
            "followers share a resource"
        );
        assert!(!reservations.is_free(1));
        reservations.advance(0, first, 6.0);
        assert!(
            !reservations.is_free(1),
            "the second holder has not entered yet"
        );
        reservations.release(0, second);
        assert!(
            reservations.try_acquire(1, third),
            "the first holder is past the conflict"
        );
        assert!(reservations.is_free(2));
        reservations.advance(1, third, 2.0);
        reservations.release(0, first);
        assert!(
            !reservations.try_acquire(0, first),
            "the walker is still in the way"
        );
        reservations.release(1, third);
        assert!(reservations.is_free(0));
    }
}
