//! The multi-task soft Q network (docs/algorithm.md, section 2): a shared trunk on concat(obs,
//! action) and one `Linear+ReLU, Linear+ReLU, Linear(H -> 1)` head per task.

use hiu_shared::nn::{
    init_trunk_and_heads, InputGrad, Linear, MlpHead, ParamLayout, Rows, RowsMut,
};
use hiu_shared::policy::PolicyNet;
use hiu_shared::{Real, Rng};

#[derive(Clone, Debug)]
pub struct QNet {
    pub obs_dim: usize,
    pub action_dim: usize,
    pub hidden: usize,
    trunk: Linear,
    heads: Vec<MlpHead>,
    n_params: usize,
}

/// Which rows each head reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HeadInput {
    /// Every head sees the same (obs, action) rows: the critic at the replayed action.
    Shared,
    /// Head j sees its own block j of rows: (obs, a_j) with a_j from policy j, as the soft
    /// targets and the actor loss need. The trunk runs once per block, each head once.
    PerTask,
}

/// Inputs, activations and gradients of a Q forward/backward pass, allocated once.
#[derive(Clone, Debug)]
pub struct QBuffers<R> {
    /// Rows per block (the batch size) this was allocated for.
    pub capacity: usize,
    rows: usize,
    mode: HeadInput,
    /// concat(obs, action) rows: `rows` of them (Shared) or one block of `rows` per task.
    pub input: Vec<R>,
    /// Q_j per row, one vector per head.
    pub q: Vec<Vec<R>>,
    /// Loss gradient with respect to `q`, filled by the caller before `backward`.
    pub d_q: Vec<Vec<R>>,
    /// Gradient with respect to `input`, written by `backward` when asked.
    pub d_input: Vec<R>,
    trunk: Vec<R>,
    hidden1: Vec<Vec<R>>,
    hidden2: Vec<Vec<R>>,
    d_trunk: Vec<R>,
    d_hidden1: Vec<R>,
    d_hidden2: Vec<R>,
}

impl<R> QBuffers<R> {
    /// The values these buffers hold (the memory check counts them).
    pub fn floats(&self) -> usize {
        let nested = |v: &[Vec<R>]| v.iter().map(Vec::len).sum::<usize>();
        self.input.len()
            + nested(&self.q)
            + nested(&self.d_q)
            + self.d_input.len()
            + self.trunk.len()
            + nested(&self.hidden1)
            + nested(&self.hidden2)
            + self.d_trunk.len()
            + self.d_hidden1.len()
            + self.d_hidden2.len()
    }
}

impl QNet {
    /// The critic of `policy`: its observations and actions in, its width, a head per task.
    pub fn for_policy(policy: &PolicyNet) -> Self {
        QNet::new(
            policy.obs_dim,
            policy.action_dim,
            policy.hidden,
            policy.n_tasks(),
        )
    }

    pub fn new(obs_dim: usize, action_dim: usize, hidden: usize, n_heads: usize) -> Self {
        let mut layout = ParamLayout::new();
        let trunk = layout.linear(obs_dim + action_dim, hidden);
        let heads = (0..n_heads)
            .map(|_| MlpHead::new(&mut layout, hidden, hidden, 1))
            .collect();
        QNet {
            obs_dim,
            action_dim,
            hidden,
            trunk,
            heads,
            n_params: layout.len(),
        }
    }

    pub fn n_params(&self) -> usize {
        self.n_params
    }

    pub fn n_heads(&self) -> usize {
        self.heads.len()
    }

    /// The heads, one per task in task order (the compound task's last).
    pub fn heads(&self) -> &[MlpHead] {
        &self.heads
    }

    fn input_dim(&self) -> usize {
        self.obs_dim + self.action_dim
    }

    /// Every layer: the trunk, then each head's.
    pub fn layers(&self) -> impl Iterator<Item = Linear> + Clone + '_ {
        std::iter::once(self.trunk).chain(self.heads.iter().flat_map(MlpHead::layers))
    }

    pub fn init<R: Real>(&self, rng: &mut Rng) -> Vec<R> {
        init_trunk_and_heads(&self.trunk, &self.heads, self.n_params, rng)
    }

    pub fn buffers<R: Real>(&self, capacity: usize) -> QBuffers<R> {
        let (t, h) = (self.n_heads(), self.hidden);
        QBuffers {
            capacity,
            rows: 0,
            mode: HeadInput::Shared,
            input: vec![R::zero(); t * capacity * self.input_dim()],
            q: vec![vec![R::zero(); capacity]; t],
            d_q: vec![vec![R::zero(); capacity]; t],
            d_input: vec![R::zero(); t * capacity * self.input_dim()],
            trunk: vec![R::zero(); t * capacity * h],
            hidden1: vec![vec![R::zero(); capacity * h]; t],
            hidden2: vec![vec![R::zero(); capacity * h]; t],
            d_trunk: vec![R::zero(); t * capacity * h],
            d_hidden1: vec![R::zero(); capacity * h],
            d_hidden2: vec![R::zero(); capacity * h],
        }
    }

    /// Writes rows `concat(obs, action)` into input block `block` (block 0 for `Shared`) of a
    /// pass over `block_rows` rows, starting at row `first_row` of the block.
    pub fn set_input<R: Real>(
        &self,
        buf: &mut QBuffers<R>,
        block: usize,
        block_rows: usize,
        first_row: usize,
        obs: &[R],
        action: &[R],
    ) {
        let (o, a, d) = (self.obs_dim, self.action_dim, self.input_dim());
        let rows = obs.len() / o;
        assert!(
            first_row + rows <= block_rows,
            "rows {first_row}..{} exceed the block of {block_rows}",
            first_row + rows
        );
        let start = (block * block_rows + first_row) * d;
        for r in 0..rows {
            let row = &mut buf.input[start + r * d..start + (r + 1) * d];
            row[..o].copy_from_slice(&obs[r * o..(r + 1) * o]);
            row[o..].copy_from_slice(&action[r * a..(r + 1) * a]);
        }
    }

    fn trunk_rows(&self, rows: usize, mode: HeadInput) -> usize {
        match mode {
            HeadInput::Shared => rows,
            HeadInput::PerTask => rows * self.n_heads(),
        }
    }

    fn head_block(&self, head: usize, rows: usize, mode: HeadInput) -> usize {
        match mode {
            HeadInput::Shared => 0,
            HeadInput::PerTask => head * rows,
        }
    }

    /// Evaluates every head on `rows` rows of the input already set, writing `buf.q`.
    pub fn forward<R: Real>(
        &self,
        params: &[R],
        buf: &mut QBuffers<R>,
        rows: usize,
        mode: HeadInput,
    ) {
        assert!(
            rows <= buf.capacity,
            "batch of {rows} exceeds Q buffer capacity {}",
            buf.capacity
        );
        buf.rows = rows;
        buf.mode = mode;
        let (d, h) = (self.input_dim(), self.hidden);
        let trunk_rows = self.trunk_rows(rows, mode);
        self.trunk.forward(
            params,
            Rows::dense(&buf.input[..trunk_rows * d], trunk_rows, d),
            RowsMut::dense(&mut buf.trunk[..trunk_rows * h], trunk_rows, h),
            true,
        );
        for (j, head) in self.heads.iter().enumerate() {
            let start = self.head_block(j, rows, mode) * h;
            head.forward(
                params,
                Rows::dense(&buf.trunk[start..start + rows * h], rows, h),
                RowsMut::dense(&mut buf.hidden1[j][..rows * h], rows, h),
                RowsMut::dense(&mut buf.hidden2[j][..rows * h], rows, h),
                RowsMut::dense(&mut buf.q[j][..rows], rows, 1),
            );
        }
    }

    /// Backpropagates `buf.d_q` through the last forward. Parameter gradients go to `grads`
    /// (overwritten) when given; the input gradient to `buf.d_input` when `input_grad`.
    pub fn backward<R: Real>(
        &self,
        params: &[R],
        buf: &mut QBuffers<R>,
        mut grads: Option<&mut [R]>,
        input_grad: bool,
    ) {
        let (rows, mode) = (buf.rows, buf.mode);
        let (d, h) = (self.input_dim(), self.hidden);
        let trunk_rows = self.trunk_rows(rows, mode);
        for (j, head) in self.heads.iter().enumerate() {
            let start = self.head_block(j, rows, mode) * h;
            head.backward(
                params,
                Rows::dense(&buf.trunk[start..start + rows * h], rows, h),
                Rows::dense(&buf.hidden1[j][..rows * h], rows, h),
                Rows::dense(&buf.hidden2[j][..rows * h], rows, h),
                Rows::dense(&buf.d_q[j][..rows], rows, 1),
                RowsMut::dense(&mut buf.d_hidden1[..rows * h], rows, h),
                RowsMut::dense(&mut buf.d_hidden2[..rows * h], rows, h),
                grads.as_deref_mut(),
                Some(InputGrad {
                    dx: RowsMut::dense(&mut buf.d_trunk[start..start + rows * h], rows, h),
                    // Shared: every head adds into the same block; per task: each its own.
                    accumulate: mode == HeadInput::Shared && j > 0,
                    through_input_relu: true,
                }),
            );
        }
        let d_trunk = Rows::dense(&buf.d_trunk[..trunk_rows * h], trunk_rows, h);
        if let Some(g) = grads {
            self.trunk.backward_params(
                Rows::dense(&buf.input[..trunk_rows * d], trunk_rows, d),
                d_trunk,
                g,
            );
        }
        if input_grad {
            self.trunk.backward_input(
                params,
                d_trunk,
                RowsMut::dense(&mut buf.d_input[..trunk_rows * d], trunk_rows, d),
                false,
                None,
            );
        }
    }
}
