# One shard of a coteleop study per index of a Kubernetes Indexed Job.
#
#   kubectl apply -f examples/cluster/indexed_job.yaml
#
# The image holds the coteleop binary and the repository's scenes and
# studies (for example built from this repository with `cargo build
# --release` and the binary copied to /usr/local/bin). Kubernetes gives each
# pod JOB_COMPLETION_INDEX; an Indexed Job does not tell a pod how many
# indices there are, so --shard-count repeats `completions`. The results
# volume must be shared by every pod (ReadWriteMany). Kubernetes sends
# SIGTERM when it stops a pod: the shard keeps its finished runs, and
# --resume lets a retried pod skip them. When the Job completes, run
# `coteleop sweep merge /results/paper_robustness` in a pod with the volume.
apiVersion: batch/v1
kind: Job
metadata:
  name: coteleop-paper-robustness
spec:
  completionMode: Indexed
  completions: 8
  parallelism: 8
  backoffLimitPerIndex: 2
  maxFailedIndexes: 8
  # A retried pod starts only once the old one has stopped (a shard runs
  # in one process at a time; coteleop also locks the shard's folder).
  podReplacementPolicy: Failed
  podFailurePolicy:
    rules:
      # Preemption, eviction, a node drained: retried without counting
      # against backoffLimitPerIndex (--resume keeps the finished runs).
      - action: Ignore
        onPodConditions:
          - type: DisruptionTarget
      # Exit 2 is a bad study or scene: a retry cannot help, fail the index.
      - action: FailIndex
        onExitCodes:
          containerName: sweep
          operator: In
          values: [2]
  template:
    spec:
      restartPolicy: Never
      terminationGracePeriodSeconds: 60
      containers:
        - name: sweep
          image: coteleop:latest
          workingDir: /opt/coteleop
          command:
            - coteleop
            - sweep
            - studies/paper_robustness.toml
            - --shard
            - auto
            - --shard-count
            - "8"
            - --jobs
            - "2"
            - --out
            - /results/paper_robustness
            - --resume
          resources:
            requests:
              cpu: "2"
              memory: 1Gi
          volumeMounts:
            - name: results
              mountPath: /results
      volumes:
        - name: results
          persistentVolumeClaim:
            claimName: coteleop-results
