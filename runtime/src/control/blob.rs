//! [`BlobController`]: whichever controller a blob's controller section names, so that a
//! caller (the serial server, the C ABI, the host's tools) dispatches on the blob once, here.
use super::{Action, Controller, DvfController, DvfReward, Objective, WvfController};
use crate::format::ControllerDesc;
use crate::{Error, Model, Result};

/// The blob's own controller: a [`WvfController`] or a [`DvfController`], as its controller
/// section says. The DVF variant holds its observation history inline (there is no allocator
/// to box it); a caller holds one, so the size difference costs nothing.
#[allow(clippy::large_enum_variant)]
pub enum BlobController<'m, 'a, 's> {
    /// A World Value Function blob.
    Wvf(WvfController<'m, 'a, 's>),
    /// A Diffusion Value Function blob.
    Dvf(DvfController<'m, 'a, 's>),
}

impl<'m, 'a, 's> BlobController<'m, 'a, 's> {
    /// The controller `model` names, in `scratch` (at least [`super::required_scratch`]
    /// bytes); a DVF values futures with `reward`. A blob without a controller section is
    /// [`Error::ControllerMismatch`].
    pub fn new(model: &'m Model<'a>, scratch: &'s mut [u8], reward: DvfReward) -> Result<Self> {
        match model.controller() {
            ControllerDesc::Wvf(_) => Ok(Self::Wvf(WvfController::new(model, scratch)?)),
            ControllerDesc::Dvf(_) => Ok(Self::Dvf(DvfController::new(model, scratch, reward)?)),
            ControllerDesc::None => Err(Error::ControllerMismatch),
        }
    }

    /// Values a DVF's futures with `reward` from now on ([`DvfController::set_reward`]); a
    /// WVF has no reward to set and accepts any.
    pub fn set_reward(&mut self, reward: DvfReward) -> Result<()> {
        match self {
            Self::Wvf(_) => Ok(()),
            Self::Dvf(dvf) => dvf.set_reward(reward),
        }
    }

    /// The action after `history`, the episode's observations oldest first (`observation_dim`
    /// values each), for a caller that keeps the history itself: a WVF acts on the last
    /// observation, a DVF on as many as its context needs. The controller's own history is
    /// neither read nor changed.
    pub fn act_after(
        &mut self,
        history: &[f32],
        objective: Objective<'_>,
        seed: u64,
    ) -> Result<Action> {
        match self {
            Self::Wvf(wvf) => {
                let dim = usize::from(wvf.model().metadata().observation_dim);
                let wrong = || Error::WrongLength {
                    expected: dim,
                    found: history.len(),
                };
                if dim == 0 || !history.len().is_multiple_of(dim) {
                    return Err(wrong());
                }
                let current = history.chunks_exact(dim).last().ok_or_else(wrong)?;
                wvf.act(current, objective, seed)
            }
            Self::Dvf(dvf) => dvf.act_after(history, objective, seed),
        }
    }
}

impl Controller for BlobController<'_, '_, '_> {
    fn reset(&mut self) {
        match self {
            Self::Wvf(wvf) => wvf.reset(),
            Self::Dvf(dvf) => dvf.reset(),
        }
    }

    fn act(&mut self, observation: &[f32], objective: Objective<'_>, seed: u64) -> Result<Action> {
        match self {
            Self::Wvf(wvf) => wvf.act(observation, objective, seed),
            Self::Dvf(dvf) => dvf.act(observation, objective, seed),
        }
    }
}
